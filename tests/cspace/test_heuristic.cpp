// The heuristic (marching-voxel) mode against a literal transcription of DESIGN §4: every corner
// sampled, straddle test, 26-neighbour dilation, intersection.
#include <gtest/gtest.h>

#include <numbers>

#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

std::vector<std::uint64_t> reference(const Workspace& w, const std::vector<Measurement>& ms, double eps, int n) {
  const RayShooter s(w);
  const Grid g(w.bbox(), n);
  std::vector<std::uint8_t> keep(static_cast<std::size_t>(n) * n * n, 1);
  for (const Measurement& m : ms) {
    std::vector<std::uint8_t> st(keep.size(), 0);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k) {
          bool ge = false, le = false;
          for (int c = 0; c < 8; ++c) {
            const Pose<double> q{g.x_at(i + (c & 1)), g.y_at(j + ((c >> 1) & 1)), g.theta_at(k + (c >> 2))};
            if (w.locate({q.x, q.y}) == Location::Outside) continue;  // W is closed: boundary corners count
            const double th = q.theta;
            const Point2 p{q.x + m.motion.dx * std::cos(th) - m.motion.dy * std::sin(th),
                           q.y + m.motion.dx * std::sin(th) + m.motion.dy * std::cos(th)};
            if ((m.motion.dx != 0 || m.motion.dy != 0) && w.locate(p) == Location::Outside) continue;
            const double h = s.shoot(p, Point2{std::cos(th + m.motion.dtheta), std::sin(th + m.motion.dtheta)}).distance;
            ge = ge || h >= m.distance - eps;
            le = le || h <= m.distance + eps;
          }
          st[(static_cast<std::size_t>(i) * n + j) * n + k] = ge && le;
        }
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k) {
          bool any = false;
          for (int di = -1; di <= 1; ++di)
            for (int dj = -1; dj <= 1; ++dj)
              for (int dk = -1; dk <= 1; ++dk) {
                const int a = i + di, b = j + dj, c = (k + dk + n) % n;
                if (a >= 0 && a < n && b >= 0 && b < n) any = any || st[(static_cast<std::size_t>(a) * n + b) * n + c];
              }
          keep[(static_cast<std::size_t>(i) * n + j) * n + k] &= any;
        }
  }
  std::vector<std::uint64_t> keys;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k)
        if (keep[(static_cast<std::size_t>(i) * n + j) * n + k]) keys.push_back(VoxelCloud::key_of(i, j, k));
  return keys;
}

TEST(Heuristic, MatchesTheLiteralDefinition) {
  std::vector<Workspace> ws{read_poly(test::map_path("lab_lidar.poly")), read_poly(test::map_path("square_room_2m.poly"))};
  SceneOptions holes;
  holes.holes = 2;
  ws.push_back(generate_scene(3, holes));
  Rng rng(6);
  int compared = 0;
  for (const Workspace& w : ws) {
    const Localizer L(w);
    const RayShooter s(w);
    for (int trial = 0; trial < 4; ++trial) {
      const Point2 p = test::random_point_in(w, rng);
      const Pose<double> q{p.x, p.y, rng.uniform(-3, 3)};
      std::vector<Measurement> ms;
      for (int i = 0; i < 1 + trial; ++i) {
        Measurement m;
        m.motion = {trial == 3 ? 0.05 : 0.0, 0, i * std::numbers::pi / 4};
        const Pose<double> sp = compose(q, m.motion);
        if (w.locate({sp.x, sp.y}) != Location::Inside) continue;
        m.distance = s.h(sp.x, sp.y, sp.theta);
        ms.push_back(m);
      }
      if (ms.empty()) continue;
      for (int n : {12, 21}) {
        LocalizeOptions o;
        o.mode = Mode::Heuristic;
        o.resolution = n;
        o.tolerance = 0.01;
        ASSERT_EQ(L.localize(ms, o).cloud.keys(), reference(w, ms, 0.01, n)) << w.name() << " n=" << n;
        ++compared;
      }
    }
  }
  EXPECT_GE(compared, 20);
}

}  // namespace
}  // namespace fdml
