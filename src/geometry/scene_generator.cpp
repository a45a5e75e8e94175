#include "fdml/geometry/scene_generator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "fdml/error.hpp"

namespace fdml {
namespace {

Ring star_polygon(Rng& rng, int n, double radius, double roughness, Point2 centre) {
  std::vector<double> angles(n);
  // Jittered angles keep every gap well below π, so the star polygon is simple.
  for (int i = 0; i < n; ++i)
    angles[i] = 2 * std::numbers::pi * (i + rng.uniform(0.05, 0.95)) / n;
  Ring ring;
  for (double a : angles) {
    const double r = radius * rng.uniform(1 - roughness, 1 + roughness);
    ring.push_back({centre.x + r * std::cos(a), centre.y + r * std::sin(a)});
  }
  return ring;
}

}  // namespace

Workspace generate_scene(std::uint64_t seed, const SceneOptions& opt) {
  Rng rng(seed);
  for (int attempt = 0; attempt < 100; ++attempt) {
    std::vector<Ring> rings{star_polygon(rng, opt.vertices, opt.mean_radius, opt.roughness, {0, 0})};
    try {
      Workspace outer = Workspace::from_rings(rings);
      int placed = 0;
      for (int tries = 0; placed < opt.holes && tries < 200 * (opt.holes + 1); ++tries) {
        const BBox2 b = outer.bbox();
        const Point2 c{rng.uniform(b.xmin, b.xmax), rng.uniform(b.ymin, b.ymax)};
        const double r = opt.hole_radius * opt.mean_radius * rng.uniform(0.6, 1.4);
        std::vector<Ring> candidate = rings;
        candidate.push_back(star_polygon(rng, opt.hole_vertices, r, 0.3, c));
        try {
          Workspace::from_rings(candidate);
        } catch (const InvalidWorkspace&) {
          continue;
        }
        rings = std::move(candidate);
        ++placed;
      }
      if (placed < opt.holes) continue;
      Workspace w = Workspace::from_rings(std::move(rings));
      w.set_name("random-" + std::to_string(seed));
      return w;
    } catch (const InvalidWorkspace&) {
      continue;
    }
  }
  throw InvalidWorkspace("generate_scene: no valid scene found for seed " + std::to_string(seed));
}

}  // namespace fdml
