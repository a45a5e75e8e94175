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

double distance_to_segment(Point2 p, Point2 a, Point2 b) {
  const double dx = b.x - a.x, dy = b.y - a.y, l2 = dx * dx + dy * dy;
  const double t = l2 > 0 ? std::clamp(((p.x - a.x) * dx + (p.y - a.y) * dy) / l2, 0.0, 1.0) : 0.0;
  return std::hypot(p.x - (a.x + t * dx), p.y - (a.y + t * dy));
}

double distance_to_ring(Point2 p, const Ring& r) {
  double d = INFINITY;
  for (std::size_t i = 0; i < r.size(); ++i) d = std::min(d, distance_to_segment(p, r[i], r[(i + 1) % r.size()]));
  return d;
}

// A hole drawn about centre c contains c and the disc of radius `inner` about it, and lies in the
// disc of radius `outer`.
struct Disc {
  Point2 c;
  double inner, outer;
};

Disc disc_of(const Ring& hole, Point2 c) {
  double outer = 0;
  for (const Point2& v : hole) outer = std::max(outer, std::hypot(v.x - c.x, v.y - c.y));
  return {c, distance_to_ring(c, hole), outer};
}

enum class Fit { Valid, Invalid, Unknown };

// What the discs alone settle about adding hole h, with a margin far above the rounding of these
// doubles; Workspace::from_rings decides the rest. Dense holes would otherwise cost a full
// validation of every ring per try. `near` receives the placed holes whose discs come within the
// margin of h's: the only ones that can cross or hold it.
Fit fits(const Disc& h, const Workspace& outer, const std::vector<Disc>& placed, double scale,
         std::vector<std::size_t>& near) {
  const double margin = 1e-9 * scale;
  near.clear();
  if (outer.locate(h.c) != Location::Inside) return Fit::Invalid;  // the hole holds c
  const bool clear_of_outer = distance_to_ring(h.c, outer.rings().front()) > h.outer + margin;
  for (std::size_t j = 0; j < placed.size(); ++j) {
    const Disc& d = placed[j];
    const double gap = std::hypot(h.c.x - d.c.x, h.c.y - d.c.y);
    if (gap < h.inner - margin || gap < d.inner - margin) return Fit::Invalid;  // one holds the other's centre
    if (gap <= h.outer + d.outer + margin) near.push_back(j);
  }
  return clear_of_outer && near.empty() ? Fit::Valid : Fit::Unknown;
}

}  // namespace

Workspace generate_scene(std::uint64_t seed, const SceneOptions& opt) {
  if (opt.vertices < 3 || opt.vertices > kMaxSceneVertices)
    throw InvalidWorkspace("generate_scene: vertices must be in [3, " + std::to_string(kMaxSceneVertices) + "], found " +
                           std::to_string(opt.vertices));
  if (opt.holes < 0 || opt.holes > kMaxSceneHoles)
    throw InvalidWorkspace("generate_scene: holes must be in [0, " + std::to_string(kMaxSceneHoles) + "], found " +
                           std::to_string(opt.holes));
  if (opt.hole_vertices < 3 || opt.hole_vertices > kMaxSceneVertices)
    throw InvalidWorkspace("generate_scene: hole vertices must be in [3, " + std::to_string(kMaxSceneVertices) + "]");
  // Areas of polygons far below 1e-100 underflow, and every one would be refused as degenerate.
  if (!(opt.mean_radius >= 1e-100 && opt.mean_radius <= 1e100))
    throw InvalidWorkspace("generate_scene: the radius must be in [1e-100, 1e100]");
  if (!(opt.roughness >= 0 && opt.roughness < 1) || !(opt.hole_radius > 0 && opt.hole_radius < 1))
    throw InvalidWorkspace("generate_scene: roughness must be in [0, 1) and the hole radius in (0, 1)");
  Rng rng(seed);
  // Placing holes is what fails, and dense holes fail in every attempt: the tries are counted
  // over all of them.
  long tries_left = 10L * 200 * (opt.holes + 1);
  for (int attempt = 0; attempt < 100 && tries_left > 0; ++attempt) {
    std::vector<Ring> rings{star_polygon(rng, opt.vertices, opt.mean_radius, opt.roughness, {0, 0})};
    try {
      Workspace outer = Workspace::from_rings(rings);
      std::vector<Disc> placed;
      std::vector<std::size_t> near_holes;
      for (int tries = 0; static_cast<int>(placed.size()) < opt.holes && tries < 200 * (opt.holes + 1) && tries_left > 0;
           ++tries, --tries_left) {
        const BBox2 b = outer.bbox();
        const Point2 c{rng.uniform(b.xmin, b.xmax), rng.uniform(b.ymin, b.ymax)};
        const double r = opt.hole_radius * opt.mean_radius * rng.uniform(0.6, 1.4);
        Ring hole = star_polygon(rng, opt.hole_vertices, r, 0.3, c);
        const Disc d = disc_of(hole, c);
        const Fit fit = fits(d, outer, placed, opt.mean_radius, near_holes);
        if (fit == Fit::Invalid) continue;
        if (fit == Fit::Unknown) {
          // Validity is a condition on each ring and each pair of rings: only the outer ring and
          // the holes whose discs meet this one's can object to it.
          std::vector<Ring> near{rings.front()};
          for (const std::size_t j : near_holes) near.push_back(rings[j + 1]);
          near.push_back(hole);
          try {
            Workspace::from_rings(std::move(near));
          } catch (const InvalidWorkspace&) {
            continue;
          }
        }
        rings.push_back(std::move(hole));
        placed.push_back(d);
      }
      if (static_cast<int>(placed.size()) < opt.holes) continue;
      Workspace w = Workspace::from_rings(std::move(rings));
      w.set_name("random-" + std::to_string(seed));
      return w;
    } catch (const InvalidWorkspace&) {
      continue;
    }
  }
  if (opt.holes == 0)
    throw InvalidWorkspace("generate_scene: no valid polygon found for seed " + std::to_string(seed) + " in 100 attempts");
  throw InvalidWorkspace("generate_scene: no valid scene found for seed " + std::to_string(seed) + " (" +
                         std::to_string(opt.holes) + " holes of radius " + std::to_string(opt.hole_radius) +
                         " may not fit)");
}

}  // namespace fdml
