#pragma once
// Helpers shared by the tests: bundled scenes and seeded sampling.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <string>
#include <vector>

#include "fdml/geometry/pose.hpp"
#include "fdml/geometry/predicates.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/geometry/scene_generator.hpp"
#include "fdml/io/map.hpp"
#include "fdml/localize/localizer.hpp"

namespace fdml::test {

/// FDML_TEST_SCALE (default 1): the sanitizer builds run the property tests with fewer cases and
/// on coarser grids (scripts/sanitize sets 0.025 under ASan, 0.05 under TSan), never with different assertions.
inline double test_scale() {
  const char* s = std::getenv("FDML_TEST_SCALE");
  const double f = s ? std::atof(s) : 1.0;
  return f > 0 && f < 1 ? f : 1.0;
}

/// n scaled by FDML_TEST_SCALE, at least `at_least`.
inline int scaled(int n, int at_least = 1) {
  return std::min(n, std::max(at_least, static_cast<int>(n * test_scale())));
}

/// Whether FDML_TEST_SCALE reduces this run (the sanitizer builds).
inline bool reduced() { return test_scale() < 1; }

/// `full` in a full run, `small` in a reduced one: memory and threading errors show on the same
/// code paths at a coarser resolution, at a fraction of the cost under the sanitizers.
inline int resolution(int full, int small) { return reduced() ? small : full; }

/// Whether case `i` of a fixed enumeration runs: all of them at scale 1, every ⌈1/f⌉-th at
/// FDML_TEST_SCALE = f, so a scaled run still visits every scene and variant of the enumeration.
inline bool sampled(long i) {
  return i % static_cast<long>(std::ceil(1 / test_scale())) == 0;
}

/// The reflex vertices of w (a right turn, free space on the left), where h jumps.
inline std::vector<Point2> reflex_vertices(const Workspace& w) {
  std::vector<Point2> out;
  for (const Ring& ring : w.rings())
    for (std::size_t v = 0; v < ring.size(); ++v)
      if (orientation(ring[(v + ring.size() - 1) % ring.size()], ring[v], ring[(v + 1) % ring.size()]) < 0)
        out.push_back(ring[v]);
  return out;
}

inline std::string map_path(const std::string& file) { return std::string(FDML_DATA_DIR) + "/maps/" + file; }

inline std::vector<std::string> shipped_maps() {
  return {"checkpoint.poly", "lab.poly", "lab_lidar.poly", "lab_refined4.poly", "scene01.poly",
          "square_room.poly", "square_room_2m.poly"};
}

/// Scenes for property tests: shipped maps plus generated ones with holes.
inline std::vector<Workspace> test_scenes() {
  std::vector<Workspace> s;
  for (const char* f : {"lab_lidar.poly", "checkpoint.poly", "square_room_2m.poly", "scene01.poly"})
    s.push_back(read_poly(map_path(f)));
  SceneOptions holes;
  holes.vertices = 30;
  holes.holes = 3;
  s.push_back(generate_scene(11, holes));
  s.push_back(generate_scene(12));
  return s;
}

/// Exact readings of the shooter's map from q after each motion (relative to q, DESIGN §1).
inline std::vector<Measurement> readings(const RayShooter& s, const Pose<double>& q, const std::vector<Motion<double>>& gs) {
  std::vector<Measurement> ms;
  for (const Motion<double>& g : gs) {
    Measurement m;
    m.motion = g;
    const Pose<double> p = compose(q, g);
    m.distance = s.h(p.x, p.y, p.theta);
    ms.push_back(m);
  }
  return ms;
}

/// k turns in place by i·π/4, i = 0 … k − 1 (the paper's schedule).
inline std::vector<Motion<double>> rotations(int k) {
  std::vector<Motion<double>> g;
  for (int i = 0; i < k; ++i) g.push_back({0, 0, i * std::numbers::pi / 4});
  return g;
}

inline Point2 random_point_in(const Workspace& w, Rng& rng) {
  const BBox2& b = w.bbox();
  for (;;) {
    const Point2 p{rng.uniform(b.xmin, b.xmax), rng.uniform(b.ymin, b.ymax)};
    if (w.locate(p) == Location::Inside) return p;
  }
}

}  // namespace fdml::test
