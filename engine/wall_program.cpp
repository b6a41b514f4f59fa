#include "wall_program.hpp"

#include <cmath>
#include <numbers>
#include <fmt/format.h>

#include "state/error.hpp"

namespace qs {

namespace {

std::int64_t length_of(const WallSegment& s, double dt) {
  if (s.steps >= 0) return s.steps;
  if (s.duration >= 0) return std::llround(s.duration / dt);
  return -1;
}

Vec3 segment_velocity(const WallSegment& s, std::int64_t m, double dt) {
  if (!s.sinusoid) return s.velocity;
  const double w = 2.0 * std::numbers::pi / s.period;
  const double a = std::sin(w * static_cast<double>(m) * dt + s.phase);
  const double b = std::sin(w * static_cast<double>(m + 1) * dt + s.phase);
  return Vec3{s.amplitude.x * (b - a) / dt, s.amplitude.y * (b - a) / dt, s.amplitude.z * (b - a) / dt};
}

std::string vec(const Vec3& v) { return fmt::format("[{}, {}, {}]", v.x, v.y, v.z); }

}  // namespace

std::vector<std::int64_t> WallProgram::lengths(double dt) const {
  std::vector<std::int64_t> out;
  for (std::size_t k = 0; k < segments.size(); ++k) {
    const std::int64_t n = length_of(segments[k], dt);
    if (n == 0)
      throw Error(fmt::format("wall '{}': motion segment {} lasts no step at dt = {} s (duration {} s)", wall, k + 1,
                              dt, segments[k].duration));
    out.push_back(n);
  }
  return out;
}

Vec3 WallProgram::velocity(std::int64_t n, double dt) const {
  std::int64_t start = 0;
  for (const WallSegment& s : segments) {
    const std::int64_t len = length_of(s, dt);
    if (len < 0 || n < start + len) return segment_velocity(s, n - start, dt);
    start += len;
  }
  return Vec3{};  // after the last segment: at rest
}

double WallProgram::max_speed(int axis) const {
  double v = 0;
  for (const WallSegment& s : segments)
    v = std::max(v, s.sinusoid ? std::abs(s.amplitude[axis]) * 2.0 * std::numbers::pi / s.period
                               : std::abs(s.velocity[axis]));
  return v;
}

std::string WallProgram::describe() const {
  std::string out = fmt::format("{} segment{}:", segments.size(), segments.size() == 1 ? "" : "s");
  for (std::size_t k = 0; k < segments.size(); ++k) {
    const WallSegment& s = segments[k];
    out += k ? "; " : " ";
    out += s.sinusoid ? fmt::format("sinusoid of amplitude {} m, period {} s{}", vec(s.amplitude), s.period,
                                    s.phase != 0 ? fmt::format(", phase {} rad", s.phase) : "")
                      : (s.velocity.x == 0 && s.velocity.y == 0 && s.velocity.z == 0 ? std::string("at rest")
                                                                                     : vec(s.velocity) + " m/s");
    if (s.steps >= 0)
      out += fmt::format(" for {} steps", s.steps);
    else if (s.duration >= 0)
      out += fmt::format(" for {} s", s.duration);
    else
      out += " to the end";
  }
  const WallSegment& last = segments.back();
  if (last.steps >= 0 || last.duration >= 0) out += "; then at rest";
  return out;
}

}  // namespace qs
