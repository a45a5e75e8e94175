#pragma once
// Helpers of the index and table tests (cspace/): a ray caster of their own, the scenes they
// cover, and a map's edge data as the localizer builds it.
#include <cmath>
#include <string>
#include <vector>

#include "cspace/enclosure.hpp"
#include "test_support.hpp"

namespace fdml::test {

/// Distance along p + t·(cos φ, sin φ) to segment [a, b], or -1 if the ray misses it (long double,
/// no predicate of the library).
inline long double ray_hit(Point2 p, long double phi, Point2 a, Point2 b) {
  const long double dx = std::cos(phi), dy = std::sin(phi);
  const long double ex = static_cast<long double>(b.x) - a.x, ey = static_cast<long double>(b.y) - a.y;
  const long double wx = static_cast<long double>(a.x) - p.x, wy = static_cast<long double>(a.y) - p.y;
  const long double den = dx * ey - dy * ex;
  if (den == 0) return -1;
  const long double t = (wx * ey - wy * ex) / den, s = (wx * dy - wy * dx) / den;
  if (t < 0 || s < -1e-12L || s > 1 + 1e-12L) return -1;
  return t;
}

struct IndexScene {
  std::string name;
  MapInterval map;
};

/// A LiDAR scan, a generated polygon with holes, and a grid: W⁺ with its seams, and W⁻ (no strips:
/// those stop rays only from beyond their gate).
inline std::vector<IndexScene> index_scenes() {
  std::vector<IndexScene> s;
  s.push_back({"lab_lidar", MapInterval(read_poly(map_path("lab_lidar.poly")))});
  SceneOptions holes;
  holes.vertices = 40;
  holes.holes = 4;
  s.push_back({"generated, holes", MapInterval(generate_scene(31, holes))});
  s.push_back({"depot grid", load_map_interval(map_path("ros/depot.yaml"))});
  return s;
}

/// A map's edge data as the localizer builds it: W⁺ with its walls, and W⁻ with its reversal (empty
/// for an exact map). Under a RoundingGuard.
struct MapEdges {
  std::vector<detail::EdgeData> outer, inner, entry;
  explicit MapEdges(const MapInterval& m) : outer(detail::make_edge_data(m.outer())) {
    detail::append_two_sided(m.walls(), outer);
    if (!m.exact()) {
      inner = detail::make_edge_data(m.inner());
      entry = detail::reversed_edges(inner);
    }
  }
};

}  // namespace fdml::test
