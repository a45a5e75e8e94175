// proofs/07 (H1): a pose that the paper's marching voxels (with dilation) lose and the certified
// mode keeps. A 4 m room with a 1 cm pillar; the robot faces the pillar from 2 m away. At n = 16
// no voxel corner's ray in the truth's neighbourhood meets the pillar, so no corner reads ≤ 2 m.
#include <gtest/gtest.h>

#include <numbers>

#include "test_support.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "fdml/io/map.hpp"

namespace fdml {
namespace {

const char* kScene =
    "# 4 x 4 m room with a 1 cm square pillar\n"
    "0 0\n4 0\n4 4\n0 4\n\n"
    "3 2.1\n3.01 2.1\n3.01 2.11\n3 2.11\n";

TEST(HeuristicCounterexample, MarchingVoxelsLoseThePoseCertifiedKeepsIt) {
  const Workspace w = parse_poly(kScene, "thin_pillar.poly");
  const Pose<double> truth{1.0, 2.105, 0.0};
  const RayShooter s(w);
  const std::vector<Measurement> ms = test::readings(s, truth, {{0, 0, 0}, {0, 0, std::numbers::pi / 2}});
  ASSERT_DOUBLE_EQ(ms[0].distance, 2.0);  // the pillar
  ASSERT_NEAR(ms[1].distance, 1.895, 1e-12);  // the north wall
  const Localizer L(w);
  LocalizeOptions o;
  o.resolution = 16;
  o.tolerance = 1e-9;
  const Grid g(w.bbox(), o.resolution);
  const int i = g.cell_x(truth.x), j = g.cell_y(truth.y), k = g.cell_theta(truth.theta);
  o.mode = Mode::Heuristic;
  const Result heuristic = L.localize(ms, o);
  EXPECT_FALSE(heuristic.cloud.contains(i, j, k)) << "the heuristic kept the truth";
  o.mode = Mode::Certified;
  const Result certified = L.localize(ms, o);
  EXPECT_TRUE(certified.cloud.contains(i, j, k)) << "the certified mode lost the truth";
  // The same holds at finer grids until the corners' rays start to hit the pillar.
  for (int n : {24, 32}) {
    o.resolution = n;
    const Grid gn(w.bbox(), n);
    o.mode = Mode::Certified;
    EXPECT_TRUE(L.localize(ms, o).cloud.contains(gn.cell_x(truth.x), gn.cell_y(truth.y), gn.cell_theta(truth.theta)));
  }
}

}  // namespace
}  // namespace fdml
