// The annulus test (proofs/03 E11): an edge that some ray of a fan meets at a distance within the
// reading is never called clear of the reading's annulus, by one edge's bound or by the grid.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>

#include "cspace/edge_grid.hpp"
#include "cspace/enclosure.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/interval/trig_table.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

using detail::Fan;

// The distance t ≥ 0 at which the ray p + t·d meets the segment [a, b], if it does (this test's
// own geometry, in doubles).
std::optional<double> ray_meets(Point2 p, Point2 d, Point2 a, Point2 b) {
  const double ex = b.x - a.x, ey = b.y - a.y, den = d.x * ey - d.y * ex;
  if (std::abs(den) < 1e-300) return std::nullopt;
  const double wx = a.x - p.x, wy = a.y - p.y;
  const double t = (wx * ey - wy * ex) / den, s = (wx * d.y - wy * d.x) / den;
  if (t < 0 || s < 0 || s > 1) return std::nullopt;
  return t;
}

double pick(Rng& rng, double lo, double hi) {
  const double u = rng.uniform();
  return u < 0.15 ? lo : u > 0.85 ? hi : rng.uniform(lo, hi);
}

// Random edges in either orientation (so positions lie on either side), narrow cones aimed near
// them, readings around where the rays cross, some far from the origin: whenever a sampled ray
// meets the edge within the reading, may_meet_annulus says it may.
TEST(Annulus, AnEdgeARayMeetsWithinTheReadingMayMeetTheAnnulus) {
  Rng rng(41);
  long met = 0, cleared = 0;
  const int trials = test::scaled(40000, 2000);
  for (int trial = 0; trial < trials; ++trial) {
    const double far = trial % 5 == 0 ? 3e5 : 0.0;
    const Point2 c{far + rng.uniform(-5, 5), -far + rng.uniform(-5, 5)};
    const double half = rng.uniform(1e-3, 0.3);
    const Point2 a{c.x + rng.uniform(-6, 6), c.y + rng.uniform(-6, 6)};
    const double yaw = rng.uniform(-std::numbers::pi, std::numbers::pi), len = rng.uniform(0.01, 3);
    const Point2 b{a.x + len * std::cos(yaw), a.y + len * std::sin(yaw)};
    const double f = rng.uniform(-0.3, 1.3);
    const Point2 target{a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)};
    const double phi = std::atan2(target.y - c.y, target.x - c.x) + rng.uniform(-0.05, 0.05);
    const double width = rng.uniform(1e-4, 0.5);
    const double at = std::hypot(target.x - c.x, target.y - c.y) * rng.uniform(0.7, 1.3);
    const double lo = std::max(0.0, at - rng.uniform(0, 0.2)), hi = at + rng.uniform(0, 0.2);
    std::vector<detail::EdgeData> edges;
    Fan fan;
    bool may = false;
    {
      RoundingGuard guard;
      Workspace w = Workspace::from_rings({{a, b, {a.x + 0.5 * (b.x - a.x) - 0.1 * std::sin(yaw), a.y + 0.5 * (b.y - a.y) + 0.1 * std::cos(yaw)}}});
      edges = detail::make_edge_data(w);
      fan.px = Interval(c.x - half, c.x + half);
      fan.py = Interval(c.y - half, c.y + half);
      fan.set_cone({std::cos(phi - width / 2), std::sin(phi - width / 2)}, {std::cos(phi + width / 2), std::sin(phi + width / 2)});
      const detail::Reading r{lo, hi};
      const double lo2 = (Interval(r.lo) * r.lo).inf(), hi2 = (Interval(r.hi) * r.hi).sup();
      // The edge a → b, whichever ring orientation make_edge_data kept.
      for (const detail::EdgeData& e : edges)
        if ((e.ax == a.x && e.ay == a.y && e.bx == b.x && e.by == b.y) || (e.ax == b.x && e.ay == b.y && e.bx == a.x && e.by == a.y))
          may = detail::may_meet_annulus(e, fan, lo2, hi2);
    }
    bool meets = false;
    for (int s = 0; s < 64 && !meets; ++s) {
      const Point2 p{pick(rng, fan.px.inf(), fan.px.sup()), pick(rng, fan.py.inf(), fan.py.sup())};
      const double ph = pick(rng, phi - width / 2, phi + width / 2);
      const auto t = ray_meets(p, {std::cos(ph), std::sin(ph)}, a, b);
      meets = t && *t >= lo && *t <= hi;
    }
    ASSERT_TRUE(may || !meets) << "trial " << trial << ": a ray meets the edge within [" << lo << ", " << hi
                               << "] but the edge was called clear of the annulus";
    met += meets;
    cleared += !may;
  }
  std::printf("%ld of %d edges met by a sampled ray within the reading; %ld called clear\n", met, trials, cleared);
  EXPECT_GT(met, trials / 10);
  EXPECT_GT(cleared, trials / 10);
}

// Whether X = p + t·u for some sampled p of P, u between the cone's vectors and t in [lo, hi].
bool sampled_in_annulus(const Fan& fan, const detail::Reading& r, Point2 x) {
  const double a0 = std::atan2(fan.cw.y, fan.cw.x);
  const double span = std::remainder(std::atan2(fan.ccw.y, fan.ccw.x) - a0, 2 * std::numbers::pi);
  constexpr int m = 16;
  for (int i = 0; i <= m; ++i)
    for (int j = 0; j <= m; ++j) {
      const double px = fan.px.inf() + (fan.px.sup() - fan.px.inf()) * i / m;
      const double py = fan.py.inf() + (fan.py.sup() - fan.py.inf()) * j / m;
      const double t = std::hypot(x.x - px, x.y - py);
      double off = std::atan2(x.y - py, x.x - px) - a0;
      off -= 2 * std::numbers::pi * std::floor(off / (2 * std::numbers::pi));
      if (t >= r.lo && t <= r.hi && off <= span) return true;
    }
  return false;
}

// Fans of boxes of 1, 4 and 16 cells a side (voxels, and the wide boxes that refinement splits
// unclassified) in the test scenes against readings near h at a pose inside them, with the cell
// limit refinement uses and a larger one: when the grid calls an annulus clear, no sampled point
// of any edge lies in it (each edge that may_meet_annulus cannot clear alone is sampled densely:
// the grid must have left it out for being far). Clear annuli are many: the test has teeth.
TEST(Annulus, AClearAnnulusOfTheGridMeetsNoEdge) {
  long clear = 0, fans = 0, sampled_edges = 0;
  for (const Workspace& w : test::test_scenes()) {
    std::vector<detail::EdgeData> edges;
    {
      RoundingGuard guard;
      edges = detail::make_edge_data(w);
    }
    const detail::EdgeGrid grid(edges, nullptr);
    const RayShooter shooter(w);
    Rng rng(43);
    for (const int n : {256, 1024}) {
      const Grid g(w.bbox(), n);
      const HeadingTable t = make_heading_table(n, 0.1, 0, 0.7, 0.0);
      for (int trial = 0; trial < test::scaled(1500, 100); ++trial) {
        const Point2 q = test::random_point_in(w, rng);
        const int side = std::array{1, 4, 16}[trial % 3];
        const long max_cells = trial % 2 ? 64 : 1024;
        const int i = std::min(g.cell_x(q.x), n - side), j = std::min(g.cell_y(q.y), n - side);
        const int k = static_cast<int>(rng.next() % (n - side + 1));
        const Pose<double> sensor = compose(Pose<double>{q.x, q.y, g.theta_at(k + 0.5)}, Motion<double>{0.1, 0, 0.7});
        if (w.locate({sensor.x, sensor.y}) == Location::Outside) continue;
        // Near the reading of a pose of the box, or anywhere up to the map's size.
        const double d = trial % 5 == 0 ? rng.uniform(0, w.bbox().width())
                                        : shooter.h(sensor.x, sensor.y, sensor.theta) + rng.uniform(-0.05, 0.05);
        const double d_lo = std::max(0.0, d - 0.01);
        const detail::Reading r{d_lo, d_lo + 0.02 * side};
        Fan fan;
        bool is_clear = false;
        std::vector<std::size_t> may;
        {
          RoundingGuard guard;
          fan = detail::make_fan(t, Interval(g.x_lo(i), g.x_hi(i + side)), Interval(g.y_lo(j), g.y_hi(j + side)), k,
                                 k + side - 1, 0.0);
          is_clear = grid.annulus_clear(fan, r, max_cells, nullptr);
          const double lo2 = (Interval(r.lo) * r.lo).inf(), hi2 = (Interval(r.hi) * r.hi).sup();
          for (std::size_t e = 0; e < edges.size(); ++e)
            if (detail::may_meet_annulus(edges[e], fan, lo2, hi2)) may.push_back(e);
        }
        ++fans;
        if (!is_clear) continue;
        ++clear;
        for (const std::size_t e : may) {
          ++sampled_edges;
          const Edge& ed = w.edges()[e];
          for (int s = 0; s <= 64; ++s) {
            const Point2 x{ed.a.x + (ed.b.x - ed.a.x) * s / 64, ed.a.y + (ed.b.y - ed.a.y) * s / 64};
            ASSERT_FALSE(sampled_in_annulus(fan, r, x)) << w.name() << " n " << n << ": edge " << e
                                                        << " has a point inside an annulus the grid called clear";
          }
        }
      }
    }
  }
  std::printf("%ld of %ld fans' annuli clear; %ld edges near them sampled\n", clear, fans, sampled_edges);
  EXPECT_GT(clear, fans / 10);
}

}  // namespace
}  // namespace fdml
