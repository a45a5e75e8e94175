// Map error (DESIGN §6): readings taken in a true map that differs from the stored one, anywhere
// inside the map interval, keep the truth in the certified cloud; folding δ into the reading
// tolerance instead does not. Proof: proofs/04-completeness.md (C5).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "fdml/cspace/grid.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

// Readings of the true map at headings θ + i·π/4 (pure rotations).
std::vector<Measurement> readings_in(const Workspace& truth_map, const Pose<double>& q, int k) {
  return test::readings(RayShooter(truth_map), q, test::rotations(k));
}

bool truth_in_cloud(const Localizer& L, const Result& r, const Pose<double>& q) {
  const Grid g(L.map().outer().bbox(), r.resolution);
  return r.cloud.contains(g.cell_x(q.x), g.cell_y(q.y), g.cell_theta(q.theta));
}

// Every vertex moved by less than δ: the boundary moves by less than δ, so the perturbed map lies
// between W ⊖ δ and W ⊕ δ. Resampled until it is a valid polygon.
Workspace perturbed(const Workspace& w, double delta, Rng& rng) {
  for (;;) {
    std::vector<Ring> rings = w.rings();
    for (Ring& r : rings)
      for (Point2& p : r) {
        const double a = rng.uniform(0, 2 * std::numbers::pi), l = 0.95 * delta * std::sqrt(rng.uniform());
        p = {p.x + l * std::cos(a), p.y + l * std::sin(a)};
      }
    try {
      return Workspace::from_rings(rings);
    } catch (const InvalidWorkspace&) {
    }
  }
}

// A pose in `w` whose first beam passes within `graze` of a random vertex: the discontinuities of
// h, where a moved wall changes the reading the most.
Pose<double> grazing_pose(const Workspace& w, Rng& rng, double graze) {
  const Ring& ring = w.rings()[rng.next() % w.rings().size()];
  const Point2 v = ring[rng.next() % ring.size()];
  const Point2 p = test::random_point_in(w, rng);
  const double th = std::atan2(v.y - p.y, v.x - p.x) + rng.uniform(-1, 1) * graze / std::hypot(v.x - p.x, v.y - p.y);
  return {p.x, p.y, wrap_angle(th)};
}

TEST(MapError, PerturbedPolygonMapsKeepTheTruth) {
  SceneOptions holes;
  holes.vertices = 24;
  holes.holes = 2;
  struct Case {
    Workspace w;
    double delta;
  };
  std::vector<Case> cases;
  cases.push_back({read_poly(test::map_path("square_room_2m.poly")), 0.05});
  cases.push_back({generate_scene(21, holes), 0.03});
  cases.push_back({read_poly(test::map_path("lab_lidar.poly")), 0.02});
  Rng rng(77);
  int trials = 0, in_cloud = 0;
  for (const Case& c : cases) {
    const Localizer L(offset_map(c.w, c.delta));
    for (int t = 0; t < test::scaled(24); ++t) {
      const Workspace truth_map = perturbed(c.w, c.delta, rng);
      const Pose<double> q = t % 2 ? grazing_pose(truth_map, rng, 0.5 * c.delta)
                                   : Pose<double>{0, 0, rng.uniform(-std::numbers::pi, std::numbers::pi)};
      Pose<double> pose = q;
      if (t % 2 == 0) {
        const Point2 p = test::random_point_in(truth_map, rng);
        pose.x = p.x;
        pose.y = p.y;
      }
      LocalizeOptions o;
      o.resolution = test::resolution(64, 32);
      o.tolerance = 1e-9;
      const Result r = L.localize(readings_in(truth_map, pose, 3 + t % 4), o);
      ASSERT_NE(r.status, Status::BudgetExceeded);
      ++trials;
      in_cloud += truth_in_cloud(L, r, pose);
      EXPECT_TRUE(truth_in_cloud(L, r, pose)) << c.w.name() << " trial " << t << " pose " << pose.x << ", " << pose.y
                                              << ", " << pose.theta;
    }
  }
  EXPECT_EQ(in_cloud, trials);
}

// The pillar room of the occupancy tests, at 10 cm pixels, with a band of unknown pixels around
// the walls and the pillars.
OccupancyGrid banded_room() {
  OccupancyGrid g;
  g.width = 40;
  g.height = 30;
  g.resolution = 0.1;
  g.origin_x = 100.0;  // far from the origin on purpose
  g.origin_y = -50.0;
  g.cells.assign(40 * 30, Occupancy::Free);
  auto pillar = [](int r, int c) { return (r >= 10 && r < 14 && c >= 10 && c < 14) || (r >= 18 && r < 21 && c >= 26 && c < 30); };
  for (int r = 0; r < 30; ++r)
    for (int c = 0; c < 40; ++c) {
      Occupancy& v = g.cells[r * 40 + c];
      if (r == 0 || c == 0 || r == 29 || c == 39 || pillar(r, c)) v = Occupancy::Occupied;
      else
        for (int dr = -1; dr <= 1; ++dr)
          for (int dc = -1; dc <= 1; ++dc)
            if (r + dr == 0 || c + dc == 0 || r + dr == 29 || c + dc == 39 || pillar(r + dr, c + dc)) v = Occupancy::Unknown;
    }
  return g;
}

TEST(MapError, UnknownPixelsResolvedAtRandomKeepTheTruth) {
  const OccupancyGrid g = banded_room();
  const Localizer L(occupancy_to_map(g));
  Rng rng(5);
  int trials = 0, in_cloud = 0, nested = 0;
  for (int t = 0; t < test::scaled(40); ++t) {
    OccupancyGrid truth_grid = g;
    const double p_occupied = rng.uniform(0.1, 0.9);
    for (Occupancy& c : truth_grid.cells)
      if (c == Occupancy::Unknown) c = rng.uniform() < p_occupied ? Occupancy::Occupied : Occupancy::Free;
    // A true map has a simple boundary: where a random choice made a 2 × 2 checkerboard, flip one
    // of the formerly unknown pixels (the stored map itself has none).
    for (bool again = true; again;) {
      again = false;
      for (int r = 0; r + 1 < g.height; ++r)
        for (int c = 0; c + 1 < g.width; ++c) {
          const int ids[4] = {r * g.width + c, r * g.width + c + 1, (r + 1) * g.width + c, (r + 1) * g.width + c + 1};
          auto is_free = [&](int k) { return truth_grid.cells[ids[k]] == Occupancy::Free; };
          if (is_free(0) != is_free(3) || is_free(1) != is_free(2) || is_free(0) == is_free(1)) continue;
          for (int k = 0; k < 4; ++k)
            if (g.cells[ids[k]] == Occupancy::Unknown) {
              truth_grid.cells[ids[k]] = is_free(k) ? Occupancy::Occupied : Occupancy::Free;
              again = true;
              break;
            }
        }
    }
    OccupancyOptions exact;
    exact.simplify_pixels = 0;
    exact.seed = Point2{g.origin_x + 2.05, g.origin_y + 0.55};  // a certainly-free pixel
    const Workspace truth_map = occupancy_to_map(truth_grid, exact).inner();
    // The true map must lie between W⁻ and W⁺: check on samples before trusting the trial.
    bool ok = true;
    for (int s = 0; s < 2000 && ok; ++s) {
      const Point2 p{rng.uniform(g.origin_x, g.origin_x + 4), rng.uniform(g.origin_y, g.origin_y + 3)};
      const Location lt = truth_map.locate(p);
      if (L.map().inner().locate(p) == Location::Inside && lt == Location::Outside) ok = false;
      if (lt == Location::Inside && L.map().outer().locate(p) == Location::Outside) ok = false;
    }
    EXPECT_TRUE(ok) << "trial " << t;
    nested += ok;
    // The robot stands on a pixel that the map shows free (map_server's meaning: unknown pixels
    // hold no position).
    auto mapped_free = [&](const Pose<double>& q) {
      const int col = static_cast<int>(std::floor((q.x - g.origin_x) / g.resolution));
      const int row = g.height - 1 - static_cast<int>(std::floor((q.y - g.origin_y) / g.resolution));
      return col >= 0 && row >= 0 && col < g.width && row < g.height && g.at(col, row) == Occupancy::Free;
    };
    Pose<double> pose;
    do {
      pose = t % 2 ? grazing_pose(truth_map, rng, 0.05) : [&] {
        const Point2 p = test::random_point_in(truth_map, rng);
        return Pose<double>{p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
      }();
    } while (!mapped_free(pose));
    LocalizeOptions o;
    o.resolution = 64;
    const Result r = L.localize(readings_in(truth_map, pose, 4 + t % 3), o);
    ++trials;
    in_cloud += truth_in_cloud(L, r, pose);
    EXPECT_TRUE(truth_in_cloud(L, r, pose)) << "trial " << t << " pose " << pose.x << ", " << pose.y << ", " << pose.theta;
  }
  EXPECT_EQ(nested, trials);
  EXPECT_EQ(in_cloud, trials);
}

TEST(MapError, DeltaAsReadingToleranceLosesTheTruth) {
  // A 4 m room with a pillar [2, 2.5] × [1, 1.5]. The true pillar is δ = 5 cm higher, so the beam at
  // heading 0 from y = 1.53 hits it at 1.5 m, where the stored map's beam passes over it and
  // meets the far wall at 3.5 m: the reading differs from the stored map's h by 2 m, not by δ.
  const double delta = 0.05;
  const Workspace stored = Workspace::from_rings({{{0, 0}, {4, 0}, {4, 4}, {0, 4}}, {{2, 1}, {2.5, 1}, {2.5, 1.5}, {2, 1.5}}});
  const Workspace truth_map =
      Workspace::from_rings({{{0, 0}, {4, 0}, {4, 4}, {0, 4}}, {{2, 1}, {2.5, 1}, {2.5, 1.5 + delta}, {2, 1.5 + delta}}});
  const Pose<double> q{0.5, 1.53, 0.0};
  const std::vector<Measurement> rs = readings_in(truth_map, q, 3);
  ASSERT_NEAR(rs[0].distance, 1.5, 1e-12);

  LocalizeOptions o;
  // Even n: heading 0 is a cell boundary, so no beam of the truth's cell (y from 1.52) turns down onto
  // the stored pillar (top at y = 1.5).
  o.resolution = 200;
  o.tolerance = delta;  // δ folded into the reading tolerance, on the stored map
  const Localizer exact(stored);
  const Result wrong = exact.localize(rs, o);
  EXPECT_FALSE(truth_in_cloud(exact, wrong, q)) << "expected the unsound variant to lose the truth";

  o.tolerance = 0;  // the sound way: the map interval
  const Localizer interval(offset_map(stored, delta));
  const Result right = interval.localize(rs, o);
  EXPECT_TRUE(truth_in_cloud(interval, right, q));
}

}  // namespace
}  // namespace fdml

namespace fdml {
namespace {

// An obstacle that the stored map has and the world lacks is not a map interval (the world's
// free space is not inside W ⊕ δ's complement of it): the reading it spoils is an outlier, which
// --max-outliers covers. Soundness review finding 2.
TEST(MapError, AnObstacleTheWorldLacksIsAnOutlierNotAMapError) {
  const Workspace stored = parse_poly("0 0\n4 0\n4 4\n0 4\n\n2 1.75\n2.5 1.75\n2.5 2.25\n2 2.25\n", "pillar.poly");
  const Workspace world = parse_poly("0 0\n4 0\n4 4\n0 4\n", "room.poly");
  const RayShooter shooter(world);
  const Pose<double> q{1, 2, 0};
  const Localizer L(offset_map(stored, 0.05));
  LocalizeOptions o;
  o.resolution = 64;
  o.tolerance = 0.01;
  const std::vector<Measurement> ms = test::readings(shooter, q, test::rotations(6));
  const Grid g(L.map().outer().bbox(), o.resolution);
  const int i = g.cell_x(q.x), j = g.cell_y(q.y), k = g.cell_theta(q.theta);
  EXPECT_FALSE(L.localize(ms, o).cloud.contains(i, j, k));  // the first reading passes where the pillar was
  o.max_outliers = 1;
  EXPECT_TRUE(L.localize(ms, o).cloud.contains(i, j, k));
}

}  // namespace
}  // namespace fdml
