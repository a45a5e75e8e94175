// The ray shooter against an independent exact reference: CGAL's exact predicates decide which
// edges the ray meets, CGAL's exact constructions give the hit points, exact comparisons pick the
// first. Every test ray is compared: hit or not, edge index, distance.
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <gtest/gtest.h>

#include <limits>
#include <numbers>

#include "fdml/error.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

using EK = CGAL::Exact_predicates_exact_constructions_kernel;

RayHit reference(const Workspace& w, Point2 o, Point2 u) {
  const EK::Point_2 po(o.x, o.y);
  const EK::Ray_2 ray(po, EK::Direction_2(u.x, u.y));
  RayHit best;
  EK::FT best_d2 = 0;
  for (int e = 0; e < static_cast<int>(w.edges().size()); ++e) {
    const Edge& ed = w.edges()[e];
    // Cheap rejection with a margin a billion times the rounding error, then exact CGAL.
    const double ax = ed.a.x - o.x, ay = ed.a.y - o.y, bx = ed.b.x - o.x, by = ed.b.y - o.y;
    const double sa = ax * u.y - ay * u.x, sb = bx * u.y - by * u.x;
    const double margin = 1e-6 * (std::abs(ax) + std::abs(ay) + std::abs(bx) + std::abs(by)) *
                          (std::abs(u.x) + std::abs(u.y));
    if ((sa > margin && sb > margin) || (sa < -margin && sb < -margin)) continue;
    if (ax * u.x + ay * u.y < -margin && bx * u.x + by * u.y < -margin) continue;
    const EK::Segment_2 seg(EK::Point_2(ed.a.x, ed.a.y), EK::Point_2(ed.b.x, ed.b.y));
    if (!CGAL::do_intersect(ray, seg)) continue;
    const auto x = CGAL::intersection(ray, seg);
    EK::FT d2;
    if (const EK::Point_2* p = boost::get<EK::Point_2>(&*x)) {
      d2 = CGAL::squared_distance(po, *p);
    } else {
      const EK::Segment_2* s = boost::get<EK::Segment_2>(&*x);
      d2 = std::min(CGAL::squared_distance(po, s->source()), CGAL::squared_distance(po, s->target()));
    }
    if (!best.hit || d2 < best_d2) {  // strict: ties keep the lowest index
      best = {true, 0, e};
      best_d2 = d2;
    }
  }
  if (best.hit) best.distance = std::sqrt(CGAL::to_double(CGAL::exact(best_d2)));  // exact(): lazy numbers round loosely
  return best;
}

struct Counts {
  long rays = 0, hits = 0;
};

void check_ray(const Workspace& w, const RayShooter& s, Point2 o, Point2 u, Counts& c) {
  const RayHit got = s.shoot(o, u), want = reference(w, o, u);
  ++c.rays;
  ASSERT_EQ(got.hit, want.hit) << "origin " << o.x << " " << o.y << " dir " << u.x << " " << u.y;
  if (!want.hit) return;
  ++c.hits;
  ASSERT_EQ(got.edge, want.edge) << "origin " << o.x << " " << o.y << " dir " << u.x << " " << u.y;
  ASSERT_NEAR(got.distance, want.distance, 1e-12 * (1 + want.distance));
}

class RayShooterVsExact : public ::testing::TestWithParam<std::string> {};

TEST_P(RayShooterVsExact, AtLeast100kRaysPerScene) {
  const Workspace w = GetParam() == "holes" ? [] {
    SceneOptions o;
    o.holes = 4;
    return generate_scene(5, o);
  }() : read_poly(test::map_path(GetParam()));
  const RayShooter s(w);
  Rng rng(42);
  Counts c;
  const auto& edges = w.edges();
  // 1. Random interior origins, random directions.
  for (int i = 0; i < test::scaled(50000); ++i) {
    const double a = rng.uniform(-std::numbers::pi, std::numbers::pi);
    check_ray(w, s, test::random_point_in(w, rng), {std::cos(a), std::sin(a)}, c);
  }
  // 2. Aimed exactly at vertices (the direction is the rounded difference) and at vertices of
  //    axis-aligned rooms from origins whose difference is exact.
  for (int i = 0; i < test::scaled(25000); ++i) {
    const Point2 o = test::random_point_in(w, rng);
    const Point2 v = edges[rng.next() % edges.size()].a;
    if (v == o) continue;
    check_ray(w, s, o, {v.x - o.x, v.y - o.y}, c);
  }
  // 3. Along edges: from behind a vertex, in the direction of its edge (grazing or collinear).
  for (int i = 0; i < test::scaled(10000); ++i) {
    const Edge& e = edges[rng.next() % edges.size()];
    const Point2 d{e.b.x - e.a.x, e.b.y - e.a.y};
    const double t = rng.uniform(0.01, 1.0);
    check_ray(w, s, {e.a.x - t * d.x, e.a.y - t * d.y}, d, c);
    check_ray(w, s, e.a, d, c);  // origin on the boundary, along its own edge
  }
  // 4. Origins on the boundary (vertices, points on edges) and outside W.
  for (int i = 0; i < test::scaled(10000); ++i) {
    const Edge& e = edges[rng.next() % edges.size()];
    const double a = rng.uniform(-std::numbers::pi, std::numbers::pi);
    check_ray(w, s, e.a, {std::cos(a), std::sin(a)}, c);
    const BBox2& b = w.bbox();
    const Point2 out{rng.uniform(b.xmin - 1, b.xmax + 1), rng.uniform(b.ymin - 1, b.ymax + 1)};
    check_ray(w, s, out, {std::cos(a), std::sin(a)}, c);
  }
  // 5. Axis-parallel rays: exactly parallel to axis-aligned walls.
  for (int i = 0; i < test::scaled(5000); ++i) {
    const Point2 o = test::random_point_in(w, rng);
    for (Point2 u : {Point2{1, 0}, Point2{-1, 0}, Point2{0, 1}, Point2{0, -1}}) check_ray(w, s, o, u, c);
  }
  EXPECT_GE(c.rays, test::scaled(100000));
  EXPECT_GT(c.hits, c.rays / 2);
  EXPECT_GT(s.exact_fallbacks(), 0) << "the adversarial rays never reached the exact path";
  std::printf("%s: %ld rays checked (%ld hits), %ld exact fallbacks\n", GetParam().c_str(), c.rays, c.hits,
              s.exact_fallbacks());
}

INSTANTIATE_TEST_SUITE_P(Scenes, RayShooterVsExact,
                         ::testing::Values("lab_lidar.poly", "checkpoint.poly", "square_room_2m.poly", "scene01.poly",
                                           "holes"),
                         [](const auto& info) {
                           std::string n = info.param;
                           return n.substr(0, n.find('.'));
                         });

TEST(RayShooter, KnownDistancesInASquare) {
  const Workspace w = parse_poly("0 0\n2 0\n2 2\n0 2\n", "sq.poly");
  const RayShooter s(w);
  EXPECT_DOUBLE_EQ(s.h(0.5, 1, 0), 1.5);
  EXPECT_DOUBLE_EQ(s.h(0.5, 1, std::numbers::pi), 0.5);
  EXPECT_NEAR(s.h(1, 1, std::numbers::pi / 4), std::sqrt(2.0), 1e-15);  // exactly into the corner
  const RayHit corner = s.shoot({1, 1}, Point2{1, 1});
  EXPECT_TRUE(corner.hit);
  EXPECT_EQ(corner.edge, 1);  // the corner (2, 2) ends edge 1 and starts edge 2: lowest index
  EXPECT_EQ(s.shoot({0, 1}, Point2{1, 0}).distance, 0);  // origin on the boundary
  EXPECT_FALSE(s.shoot({3, 3}, Point2{1, 0}).hit);       // outside, pointing away
  EXPECT_DOUBLE_EQ(s.shoot({3, 1}, Point2{-1, 0}).distance, 1);  // outside: first boundary point
}

// A NaN direction steps through no cell: it must be refused, not traversed forever.
TEST(RayShooter, RefusesRaysThatAreNotFinite) {
  const Workspace w = parse_poly("0 0\n2 0\n2 2\n0 2\n", "sq.poly");
  const RayShooter s(w);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(s.h(0.5, 1, nan), InternalError);
  EXPECT_THROW(s.h(0.5, 1, inf), InternalError);
  EXPECT_THROW(s.h(nan, 1, 0), InternalError);
  EXPECT_THROW(s.shoot({0.5, 1}, Point2{nan, nan}), InternalError);
  EXPECT_THROW(s.shoot({0.5, inf}, Point2{1, 0}), InternalError);
  EXPECT_THROW(s.shoot_exact_brute_force({0.5, 1}, Point2{nan, 0}), InternalError);
}

// The test scenes, and a grid's nominal map: many short edges.
std::vector<Workspace> scenes_and_a_grid() {
  std::vector<Workspace> maps = test::test_scenes();
  maps.push_back(load_map_interval(test::map_path("ros/tb3_sandbox.yaml")).nominal());
  return maps;
}

// RayShooter::locate against Workspace::locate on random points and on the adversarial ones of
// the crossing rule: vertices, points on edges, points level with a vertex, points just beside
// them and outside the map, on the test scenes and on a map of many short edges.
TEST(RayShooter, LocatesPointsAsTheWorkspaceDoes) {
  const std::vector<Workspace> maps = scenes_and_a_grid();
  long boundary = 0, inside = 0, total = 0;
  for (const Workspace& w : maps) {
    const RayShooter s(w);
    Rng rng(53);
    const BBox2 b = w.bbox();
    const auto& edges = w.edges();
    for (int trial = 0; trial < test::scaled(40000, 2000); ++trial) {
      const Edge& e = edges[rng.next() % edges.size()];
      const Edge& f = edges[rng.next() % edges.size()];
      Point2 p;
      switch (trial % 6) {
        case 0: p = {rng.uniform(b.xmin - 1, b.xmax + 1), rng.uniform(b.ymin - 1, b.ymax + 1)}; break;
        case 1: p = e.a; break;
        case 2: p = {e.a.x + 0.5 * (e.b.x - e.a.x), e.a.y + 0.5 * (e.b.y - e.a.y)}; break;
        case 3: p = {rng.uniform(b.xmin, b.xmax), f.a.y}; break;  // level with a vertex
        case 4: p = {std::nextafter(e.a.x, INFINITY), std::nextafter(e.a.y, -INFINITY)}; break;
        default: p = {f.a.x, rng.uniform(b.ymin, b.ymax)}; break;
      }
      const Location want = w.locate(p), got = s.locate(p);
      ASSERT_EQ(static_cast<int>(got), static_cast<int>(want)) << w.name() << " at (" << p.x << ", " << p.y << ")";
      boundary += want == Location::Boundary;
      inside += want == Location::Inside;
      ++total;
    }
  }
  std::printf("%ld points: %ld inside, %ld on the boundary\n", total, inside, boundary);
  EXPECT_GT(boundary, total / 10);
  EXPECT_GT(inside, total / 5);
}

// distance_to_boundary against the least distance_to_segment over every edge: on random points
// inside and around the test scenes and a grid's nominal map, far outside them, and a hair from
// their vertices and edges.
TEST(RayShooter, DistanceToTheBoundaryIsTheLeastOverEveryEdge) {
  const std::vector<Workspace> maps = scenes_and_a_grid();
  long far_rings = 0, total = 0;
  for (const Workspace& w : maps) {
    const RayShooter s(w);
    Rng rng(61);
    const BBox2 b = w.bbox();
    const auto& edges = w.edges();
    for (int trial = 0; trial < test::scaled(4000, 400); ++trial) {
      const Edge& e = edges[rng.next() % edges.size()];
      const double span = std::max(b.width(), b.height());
      Point2 p;
      switch (trial % 4) {
        case 0: p = {rng.uniform(b.xmin, b.xmax), rng.uniform(b.ymin, b.ymax)}; break;
        case 1: p = {rng.uniform(b.xmin - 3 * span, b.xmax + 3 * span), rng.uniform(b.ymin - 3 * span, b.ymax + 3 * span)}; break;
        case 2: p = {e.a.x + rng.uniform(-1e-9, 1e-9) * span, e.a.y + rng.uniform(-1e-9, 1e-9) * span}; break;
        default: {
          const double t = rng.uniform();
          p = {e.a.x + t * (e.b.x - e.a.x) + rng.uniform(-0.01, 0.01) * span, e.a.y + t * (e.b.y - e.a.y)};
        }
      }
      double want = std::numeric_limits<double>::infinity();
      for (const Edge& f : edges) want = std::min(want, distance_to_segment(p, f.a, f.b));
      ASSERT_EQ(s.distance_to_boundary(p), want) << w.name() << " at (" << p.x << ", " << p.y << ")";
      far_rings += want > span / 4;
      ++total;
    }
  }
  EXPECT_GT(far_rings, total / 10);  // points whose nearest edge is many cells away
}

}  // namespace
}  // namespace fdml
