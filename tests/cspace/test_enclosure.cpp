// Soundness of the enclosure of h∘g over a box: h at sample poses (exact ray shooting) must lie
// in [hL, hU], for random boxes and for boxes built around discontinuities of h.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <map>
#include <numbers>
#include <optional>

#include "cspace/enclosure.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/pose.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

using detail::Fan;

struct BoxSpec {
  int n, i0, i1, j0, j1, k0, k1;  // inclusive cell ranges
};

struct Checker {
  const Workspace& w;
  const RayShooter& shooter;
  std::vector<detail::EdgeData> edges;
  long boxes = 0, samples = 0, split = 0, readings_compared = 0, kept_beyond = 0;
  std::vector<double> leaf_widths;
  std::map<int, Grid> grids;

  // A grid's exact boundaries cost O(n) rational operations: one per resolution.
  const Grid& grid_of(int n) {
    auto it = grids.find(n);
    if (it == grids.end()) it = grids.emplace(n, Grid(w.bbox(), n)).first;
    return it->second;
  }

  Checker(const Workspace& ws, const RayShooter& s) : w(ws), shooter(s) {
    RoundingGuard g;
    edges = detail::make_edge_data(w);
  }

  // Checks the box; `forced` are extra poses (inside the box) that must be checked too.
  void check(const BoxSpec& b, const Motion<double>& g, const HeadingTable& t, Rng& rng,
             const std::vector<Pose<double>>& forced = {}) {
    const Grid& grid = grid_of(b.n);
    detail::HBounds h;
    std::vector<std::pair<double, double>> accepted, accepted_sorted;
    {
      RoundingGuard guard;
      const Fan fan = detail::make_fan(t, Interval(grid.x_lo(b.i0), grid.x_hi(b.i1 + 1)),
                                       Interval(grid.y_lo(b.j0), grid.y_hi(b.j1 + 1)), b.k0, b.k1, 0.0);
      h = detail::enclose(edges, fan);
      detail::acceptance(edges, fan, accepted);
      detail::EdgeOrder by_distance;
      detail::edges_by_distance(edges, fan.px, fan.py, by_distance);
      detail::acceptance(edges, fan, accepted_sorted, &by_distance);
    }
    // The early stop at the nearest certain hit only skips edges that the full scan drops.
    ASSERT_EQ(accepted, accepted_sorted);
    // classify() keeps the box for a reading when the reading meets the acceptance set, and
    // almost only then.
    if (h.lo <= h.hi) {
      RoundingGuard guard;
      const Fan fan = detail::make_fan(t, Interval(grid.x_lo(b.i0), grid.x_hi(b.i1 + 1)),
                                       Interval(grid.y_lo(b.j0), grid.y_hi(b.j1 + 1)), b.k0, b.k1, 0.0);
      std::vector<std::uint32_t> all(edges.size()), out;
      for (std::uint32_t e = 0; e < all.size(); ++e) all[e] = e;
      for (int r = 0; r < 6; ++r) {
        const double mid = rng.uniform(0.9 * h.lo, 1.1 * h.hi + 0.01), half = r < 3 ? 0.0 : rng.uniform(0, 0.05);
        const detail::Reading reading{mid - half, mid + half};
        const bool kept = detail::classify(edges, all.data(), all.size(), out, fan, reading, true) != detail::BoxClass::Excluded;
        const bool meets = std::any_of(accepted.begin(), accepted.end(),
                                       [&](const auto& a) { return a.first <= reading.hi && reading.lo <= a.second; });
        // Both compare squares against the same outward-rounded bounds; only a reading within a
        // rounding of an end may differ.
        const bool near_end = std::any_of(accepted.begin(), accepted.end(), [&](const auto& a) {
          return std::abs(a.first - reading.hi) < 1e-9 * (1 + a.first) || std::abs(a.second - reading.lo) < 1e-9 * (1 + a.second);
        });
        // classify tries chains (E9) only through edges nearer than the reading's lower end, so it
        // may keep a box that the acceptance set excludes, one with no consistent pose (E7 (b)).
        if (!near_end && meets) ASSERT_TRUE(kept) << "reading [" << reading.lo << ", " << reading.hi << "]";
        kept_beyond += !near_end && kept && !meets;
        ++readings_compared;
      }
    }
    if (!accepted.empty()) {
      ASSERT_GE(accepted.front().first, h.lo);
      ASSERT_LE(accepted.back().second, h.hi);
    }
    ++boxes;
    const double x0 = grid.x_at(b.i0), x1 = grid.x_at(b.i1 + 1), y0 = grid.y_at(b.j0), y1 = grid.y_at(b.j1 + 1);
    const double t0 = grid.theta_at(b.k0), t1 = grid.theta_at(b.k1 + 1);
    int valid = 0;
    auto test_pose = [&](const Pose<double>& q) {
      if (w.locate({q.x, q.y}) != Location::Inside) return;
      const Pose<double> s = compose(q, g);
      if (w.locate({s.x, s.y}) == Location::Outside) return;
      const double hv = shooter.h(s.x, s.y, s.theta);
      ++samples;
      ++valid;
      const double slack = 1e-9 * (1 + hv);
      ASSERT_GE(hv, h.lo - slack) << "pose " << q.x << " " << q.y << " " << q.theta << " box n=" << b.n << " ["
                                     << b.i0 << "," << b.i1 << "]x[" << b.j0 << "," << b.j1 << "]x[" << b.k0 << ","
                                     << b.k1 << "]";
      ASSERT_LE(hv, h.hi + slack) << "pose " << q.x << " " << q.y << " " << q.theta << " box n=" << b.n << " ["
                                     << b.i0 << "," << b.i1 << "]x[" << b.j0 << "," << b.j1 << "]x[" << b.k0 << ","
                                     << b.k1 << "]";
      // And in the acceptance set: within one reachable edge's own bounds.
      ASSERT_TRUE(std::any_of(accepted.begin(), accepted.end(),
                              [&](const auto& a) { return a.first - slack <= hv && hv <= a.second + slack; }))
          << "h = " << hv << " outside the acceptance set, pose " << q.x << " " << q.y << " " << q.theta;
    };
    for (const Pose<double>& q : forced) test_pose(q);
    for (int s = 0; s < 64; ++s) {
      // Corners and faces of the box are sampled too: that is where h jumps.
      auto coord = [&](double lo, double hi) {
        const double u = rng.uniform();
        return u < 0.15 ? lo : u > 0.85 ? std::nextafter(hi, lo) : rng.uniform(lo, hi);
      };
      test_pose({coord(x0, x1), coord(y0, y1), coord(t0, t1)});
    }
    if (valid > 0 && b.n >= 128 && b.i0 == b.i1 && b.j0 == b.j1 && b.k0 == b.k1) leaf_widths.push_back(h.hi - h.lo);
    split += accepted.size() > 1;
  }
};

std::vector<Workspace> scenes() { return test::test_scenes(); }

TEST(Enclosure, ContainsHAtSamplePosesOfRandomBoxes) {
  long total_boxes = 0, total_samples = 0, total_split = 0, total_readings = 0, total_kept_beyond = 0;
  for (const Workspace& w : scenes()) {
    const RayShooter shooter(w);
    Checker c(w, shooter);
    Rng rng(7);
    for (int m = 0; m < 6; ++m) {
      const Motion<double> g = m < 3 ? Motion<double>{0, 0, m * std::numbers::pi / 4}
                                     : Motion<double>{rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-3, 3)};
      for (int n : {8, 32, 128, 512}) {
        const HeadingTable t = make_heading_table(n, g.dx, g.dy, g.dtheta, 0.0);
        for (int b = 0; b < test::scaled(700, 50); ++b) {
          // Sizes from single voxels to a quarter of the grid, biased to small boxes.
          auto range = [&](int& lo, int& hi) {
            const int len = std::max(1, static_cast<int>(std::pow(n / 4.0, rng.uniform())));
            lo = static_cast<int>(rng.next() % (n - len + 1));
            hi = lo + len - 1;
          };
          BoxSpec s{n, 0, 0, 0, 0, 0, 0};
          range(s.i0, s.i1);
          range(s.j0, s.j1);
          range(s.k0, s.k1);
          c.check(s, g, t, rng);
          if (HasFatalFailure()) return;
        }
      }
    }
    total_boxes += c.boxes;
    total_samples += c.samples;
    total_split += c.split;
    total_readings += c.readings_compared;
    total_kept_beyond += c.kept_beyond;
    // Not trivially wide: leaf voxels at these resolutions bound h to well under the scene size.
    std::sort(c.leaf_widths.begin(), c.leaf_widths.end());
    ASSERT_FALSE(c.leaf_widths.empty());
    const double median = c.leaf_widths[c.leaf_widths.size() / 2];
    std::printf("%s: median leaf enclosure width %.3f (bbox %.2f x %.2f)\n", w.name().c_str(), median, w.bbox().width(), w.bbox().height());
    EXPECT_LT(median, 0.1 * std::max(w.bbox().width(), w.bbox().height())) << w.name();
  }
  EXPECT_GE(total_boxes, test::scaled(100000));
  EXPECT_GT(total_split, total_boxes / 20) << "acceptance sets with a gap: the set is not just the hull";
  std::printf("%ld boxes, %ld sample poses checked; %ld of %ld readings kept a box that the acceptance set excludes\n",
              total_boxes, total_samples, total_kept_beyond, total_readings);
  EXPECT_LE(total_kept_beyond, total_readings / 1000);
}

// The sorted scan skips edges that face away from a box Q ⊇ P or lie outside the narrow fan's
// cone from every point of Q (proofs/03 E10). Each arc holds every direction from Q to its edge
// (sampled, end points and near edges included), and with Q larger than P the acceptance set is
// the full scan's: a skipped edge was one that no ray of the fan reaches. Maps far from the
// origin and shrunk ones are included, where the roundings of the arcs' doubles are largest.
TEST(Enclosure, DirectionArcsHoldEveryDirectionAndSkipOnlyUnreachableEdges) {
  std::vector<Workspace> maps = scenes();
  for (const auto& [shift, scale] : {std::pair{3.0e6, 1.0}, std::pair{-7.5e5, 0.01}}) {
    std::vector<Ring> rings;
    for (const Ring& r : maps[1].rings()) {
      Ring moved;
      for (const Point2& p : r) moved.push_back({shift + scale * p.x, -0.5 * shift + scale * p.y});
      rings.push_back(moved);
    }
    maps.push_back(Workspace::from_rings(rings));
  }
  long fans = 0, arcs_checked = 0, skipped = 0;
  for (const Workspace& w : maps) {
    std::vector<detail::EdgeData> edges;
    {
      RoundingGuard guard;
      edges = detail::make_edge_data(w);
    }
    Rng rng(21);
    // Grids and heading tables cost O(n) exact or rigorous operations each: a few, built once.
    const std::array<int, 4> resolutions{64, 128, 512, 2048};
    const double reach = 0.3 * w.bbox().width();
    const std::array<Motion<double>, 3> motions{Motion<double>{0, 0, 1.3}, Motion<double>{reach, 0, -2.2},
                                                Motion<double>{-0.4 * reach, 0.7 * reach, 0.4}};
    std::vector<Grid> grids;
    std::vector<HeadingTable> tables;
    for (const int n : resolutions) {
      grids.emplace_back(w.bbox(), n);
      for (const Motion<double>& g : motions) tables.push_back(make_heading_table(n, g.dx, g.dy, g.dtheta, 0.0));
    }
    for (int trial = 0; trial < test::scaled(1500, 60); ++trial) {
      const std::size_t ni = rng.next() % resolutions.size();
      const int n = resolutions[ni];
      const Grid& grid = grids[ni];
      const HeadingTable& t = tables[ni * motions.size() + rng.next() % motions.size()];
      const int i = static_cast<int>(rng.next() % n), j = static_cast<int>(rng.next() % n), k = static_cast<int>(rng.next() % n);
      std::vector<std::pair<double, double>> full, sorted;
      detail::EdgeOrder order;
      Interval qx, qy;
      {
        RoundingGuard guard;
        const detail::Fan fan = detail::make_fan(t, Interval(grid.x_lo(i), grid.x_hi(i + 1)), Interval(grid.y_lo(j), grid.y_hi(j + 1)), k, k, 0.0);
        // Q: P, or P grown on each side by up to twice its size (the hull of several fans).
        const double wx = fan.px.sup() - fan.px.inf(), wy = fan.py.sup() - fan.py.inf();
        const double grow = rng.uniform() < 0.3 ? 0.0 : 2.0;
        qx = Interval(fan.px.inf() - grow * rng.uniform() * wx, fan.px.sup() + grow * rng.uniform() * wx);
        qy = Interval(fan.py.inf() - grow * rng.uniform() * wy, fan.py.sup() + grow * rng.uniform() * wy);
        detail::acceptance(edges, fan, full);
        detail::edges_by_distance(edges, qx, qy, order);
        detail::acceptance(edges, fan, sorted, &order);
        if (fan.narrow) ++fans;
      }
      ASSERT_EQ(full, sorted) << w.name() << " n " << n << " voxel " << i << " " << j << " " << k;
      // Directions from points of Q (corners too) to points of the edge (end points too).
      for (int s = 0; s < 24; ++s) {
        const std::uint32_t e = static_cast<std::uint32_t>(rng.next() % edges.size());
        if (order.arc_width[e] >= 4) continue;
        ++arcs_checked;
        skipped += !order.faces[e];
        auto pick = [&](double lo, double hi) {
          const double u = rng.uniform();
          return u < 0.2 ? lo : u > 0.8 ? hi : rng.uniform(lo, hi);
        };
        for (int d = 0; d < 16; ++d) {
          const double px = pick(qx.inf(), qx.sup()), py = pick(qy.inf(), qy.sup()), f = pick(0, 1);
          const detail::EdgeData& ed = edges[e];
          const double x = ed.ax + f * (ed.bx - ed.ax), y = ed.ay + f * (ed.by - ed.ay);
          // Diamond angle from the true angle: 4·(the share of the turn's diamond perimeter).
          const double phi = std::atan2(y - py, x - px), c = std::cos(phi), sn = std::sin(phi);
          const double along = sn >= 0 ? (c >= 0 ? sn / (c + sn) : 1 - c / (sn - c)) : (c < 0 ? 2 - sn / (-c - sn) : 3 + c / (c - sn));
          double off = along - order.arc_from[e];
          off -= 4 * std::floor(off / 4);
          // The sample point itself is rounded to doubles: a ulp of slack over its distance.
          const double slack = 1e-15 + 4e-16 * (std::abs(x) + std::abs(y) + 1) / std::max(std::hypot(x - px, y - py), 1e-300);
          ASSERT_TRUE(off <= order.arc_width[e] + slack || off >= 4 - slack)
              << w.name() << " edge " << e << " direction outside its arc by " << off - order.arc_width[e];
        }
      }
    }
  }
  std::printf("%ld narrow fans; %ld arcs sampled (%ld of their edges facing away)\n", fans, arcs_checked, skipped);
  EXPECT_GT(arcs_checked, test::scaled(20000, 800));
}

// Boxes around poses whose ray grazes a reflex vertex (reading the vertex or the wall behind),
// and around rays along an edge; the exact grazing pose is among the checked poses.
TEST(Enclosure, ContainsHAcrossDiscontinuities) {
  long boxes = 0;
  for (const Workspace& w : scenes()) {
    const RayShooter shooter(w);
    Checker c(w, shooter);
    Rng rng(8);
    const std::vector<Point2> reflex = test::reflex_vertices(w);
    if (reflex.empty()) continue;
    for (int trial = 0; trial < test::scaled(3000); ++trial) {
      const Point2 v = reflex[rng.next() % reflex.size()];
      const Point2 p = test::random_point_in(w, rng);
      const double phi = std::atan2(v.y - p.y, v.x - p.x);
      const int n = std::array{16, 64, 256, 1024}[rng.next() % 4];
      const Grid grid(w.bbox(), n);
      const bool translate = rng.uniform() < 0.3;
      const Motion<double> g{translate ? rng.uniform(-0.2, 0.2) : 0.0, translate ? rng.uniform(-0.2, 0.2) : 0.0,
                             rng.uniform(-3, 3)};
      // Choose the pose so that the sensor at q ⊕ g sits at p looking at v.
      const double theta = wrap_angle(phi - g.dtheta);
      const Pose<double> q{p.x - (g.dx * std::cos(theta) - g.dy * std::sin(theta)),
                           p.y - (g.dx * std::sin(theta) + g.dy * std::cos(theta)), theta};
      if (q.x < w.bbox().xmin || q.x >= w.bbox().xmax || q.y < w.bbox().ymin || q.y >= w.bbox().ymax) continue;
      const int i = grid.cell_x(q.x), j = grid.cell_y(q.y), k = grid.cell_theta(q.theta);
      const int r = static_cast<int>(rng.next() % 3);  // a voxel, or a few voxels around it
      BoxSpec s{n, std::max(0, i - r), std::min(n - 1, i + r), std::max(0, j - r), std::min(n - 1, j + r),
                std::max(0, k - r), std::min(n - 1, k + r)};
      const HeadingTable t = make_heading_table(n, g.dx, g.dy, g.dtheta, 0.0);
      c.check(s, g, t, rng, {q});
      if (HasFatalFailure()) return;
    }
    // Rays along edges: the sensor behind a vertex, looking along the edge.
    for (int trial = 0; trial < test::scaled(1000); ++trial) {
      const Edge& e = w.edges()[rng.next() % w.edges().size()];
      const double s_back = rng.uniform(0.01, 0.5);
      const Pose<double> q{e.a.x - s_back * (e.b.x - e.a.x), e.a.y - s_back * (e.b.y - e.a.y),
                           std::atan2(e.b.y - e.a.y, e.b.x - e.a.x)};
      if (w.locate({q.x, q.y}) != Location::Inside) continue;
      const int n = std::array{16, 64, 256}[rng.next() % 3];
      const Grid grid(w.bbox(), n);
      const int i = grid.cell_x(q.x), j = grid.cell_y(q.y), k = grid.cell_theta(q.theta);
      const HeadingTable t = make_heading_table(n, 0, 0, 0, 0.0);
      c.check(BoxSpec{n, i, i, j, j, k, k}, Motion<double>{0, 0, 0}, t, rng, {q});
      if (HasFatalFailure()) return;
    }
    boxes += c.boxes;
  }
  EXPECT_GT(boxes, test::scaled(10000));
}

// E12's slabs hold the sensor position of every consistent pose: boxes around poses of W (some
// looking at reflex vertices, where h jumps), readings around the exact h, any motion; the
// sensor's position meets every clause that classify() appends, and other positions of the box
// often do not (the slabs bound something).
TEST(Enclosure, SlabsHoldTheSensorPositionOfEveryConsistentPose) {
  long checked = 0, with_slabs = 0, positions = 0, cut = 0;
  for (const Workspace& w : scenes()) {
    const RayShooter shooter(w);
    Checker c(w, shooter);
    Rng rng(12);
    const std::vector<Point2> reflex = test::reflex_vertices(w);
    for (int trial = 0; trial < test::scaled(4000, 200); ++trial) {
      const bool translate = rng.uniform() < 0.3;
      const Motion<double> g{translate ? rng.uniform(-0.2, 0.2) : 0.0, translate ? rng.uniform(-0.2, 0.2) : 0.0,
                             rng.uniform(-3, 3)};
      const Point2 sensor = test::random_point_in(w, rng);
      double phi = rng.uniform(-std::numbers::pi, std::numbers::pi);
      if (!reflex.empty() && rng.uniform() < 0.4) {
        const Point2 v = reflex[rng.next() % reflex.size()];
        phi = std::atan2(v.y - sensor.y, v.x - sensor.x);
      }
      const double theta = wrap_angle(phi - g.dtheta);
      const Pose<double> q{sensor.x - (g.dx * std::cos(theta) - g.dy * std::sin(theta)),
                           sensor.y - (g.dx * std::sin(theta) + g.dy * std::cos(theta)), theta};
      if (q.x < w.bbox().xmin || q.x >= w.bbox().xmax || q.y < w.bbox().ymin || q.y >= w.bbox().ymax) continue;
      if (w.locate({q.x, q.y}) != Location::Inside) continue;
      const Pose<double> s = compose(q, g);
      const double hv = shooter.h(s.x, s.y, s.theta);
      const int n = std::array{32, 128, 512}[rng.next() % 3];
      const Grid& grid = c.grid_of(n);
      const int i = grid.cell_x(q.x), j = grid.cell_y(q.y), k = grid.cell_theta(q.theta);
      const int r = static_cast<int>(rng.next() % 3);
      const HeadingTable t = make_heading_table(n, g.dx, g.dy, g.dtheta, 0.0);
      RoundingGuard guard;
      const Fan fan = detail::make_fan(t, Interval(grid.x_lo(std::max(0, i - r)), grid.x_hi(std::min(n, i + r + 1))),
                                       Interval(grid.y_lo(std::max(0, j - r)), grid.y_hi(std::min(n, j + r + 1))),
                                       std::max(0, k - r), std::min(n - 1, k + r), 0.0);
      const detail::Reading reading{hv - rng.uniform(0, 0.05), hv + rng.uniform(0, 0.05)};
      std::vector<std::uint32_t> all(c.edges.size()), out;
      for (std::uint32_t e = 0; e < all.size(); ++e) all[e] = e;
      std::vector<detail::Slab> slabs;
      ASSERT_NE(detail::classify(c.edges, all.data(), all.size(), out, fan, reading, true, nullptr, nullptr, &slabs),
                detail::BoxClass::Excluded);
      ++checked;
      if (slabs.empty()) continue;
      ++with_slabs;
      ASSERT_TRUE(detail::slabs_meet(Interval(s.x), Interval(s.y), slabs))
          << w.name() << ": pose " << q.x << " " << q.y << " " << q.theta << ", h " << hv << ", n " << n;
      for (int a = 0; a < 8; ++a) {
        const double x = rng.uniform(fan.px.inf(), fan.px.sup()), y = rng.uniform(fan.py.inf(), fan.py.sup());
        ++positions;
        cut += !detail::slabs_meet(Interval(x), Interval(y), slabs);
      }
    }
  }
  std::printf("%ld boxes, %ld with slabs; %ld of %ld other positions of their boxes meet no slab of a clause\n", checked,
              with_slabs, cut, positions);
  EXPECT_GE(checked, test::scaled(10000, 500));
  EXPECT_GT(with_slabs, checked / 4);
  EXPECT_GT(cut, positions / 10);
}

// Voxels cut by one wall (proofs/03 E8): positions on both sides of an edge, headings into the
// wall, away from it, and along it. Every pose of W in the box stays enclosed, and when every ray
// heads into the wall and crosses it within the edge, the bound is that edge's: nothing seen
// through the wall from the box's part behind it counts.
TEST(Enclosure, BoxesCutByOneWall) {
  long hits = 0, aways = 0, boxes = 0;
  const std::array<int, 3> resolutions{256, 1024, 4096};
  const std::array<double, 3> turns{0.0, 1.1, -2.3};
  // Heading tables of fine grids cost O(n) rigorous evaluations each: built once.
  std::vector<HeadingTable> tables;
  for (const int n : resolutions)
    for (const double dtheta : turns) tables.push_back(make_heading_table(n, 0, 0, dtheta, 0.0));
  for (const Workspace& w : scenes()) {
    const RayShooter shooter(w);
    Checker c(w, shooter);
    Rng rng(9);
    for (int trial = 0; trial < test::scaled(3000, 200); ++trial) {
      const std::size_t ei = rng.next() % w.edges().size();
      const Edge& e = w.edges()[ei];
      const double s = rng.uniform(0.05, 0.95);
      const Point2 x{e.a.x + s * (e.b.x - e.a.x), e.a.y + s * (e.b.y - e.a.y)};
      const std::size_t ni = rng.next() % 3, ti = rng.next() % 3;
      const int n = resolutions[ni];
      const Grid& grid = c.grid_of(n);
      const HeadingTable& t = tables[3 * ni + ti];
      const double along = std::atan2(e.b.y - e.a.y, e.b.x - e.a.x);
      // Into the wall (the free side is on the left), away from it, or nearly along it.
      const double phi = wrap_angle(along + std::array{-std::numbers::pi / 2, std::numbers::pi / 2, 0.003}[trial % 3] +
                                    rng.uniform(-1.2, 1.2) * (trial % 3 == 2 ? 0.002 : 1.0));
      const Motion<double> g{0, 0, turns[ti]};
      const Pose<double> q{x.x, x.y, wrap_angle(phi - g.dtheta)};
      if (q.x < w.bbox().xmin || q.x >= w.bbox().xmax || q.y < w.bbox().ymin || q.y >= w.bbox().ymax) continue;
      const int i = grid.cell_x(q.x), j = grid.cell_y(q.y), k = grid.cell_theta(q.theta);
      // Poses just on the free side of the wall, which the random samples may miss.
      std::vector<Pose<double>> forced;
      const double len = std::hypot(e.b.x - e.a.x, e.b.y - e.a.y);
      for (const double d : {1e-9, 1e-6, 1e-4}) {
        const Point2 p{x.x - d * (e.b.y - e.a.y) / len, x.y + d * (e.b.x - e.a.x) / len};
        if (grid.cell_x(p.x) == i && grid.cell_y(p.y) == j) forced.push_back({p.x, p.y, q.theta});
      }
      c.check(BoxSpec{n, i, i, j, j, k, k}, g, t, rng, forced);
      if (HasFatalFailure()) return;
      ++boxes;
      RoundingGuard guard;
      const Fan fan = detail::make_fan(t, Interval(grid.x_lo(i), grid.x_hi(i + 1)), Interval(grid.y_lo(j), grid.y_hi(j + 1)), k, k, 0.0);
      int flagged = 0;
      detail::EdgeBound wall{};
      for (std::size_t f = 0; f < c.edges.size(); ++f) {
        detail::EdgeBound b;
        if (!detail::bound_edge(c.edges[f], fan, b) || !b.may_meet_positions) continue;
        ++flagged;
        if (f == ei) wall = b;
      }
      if (flagged != 1 || !wall.may_meet_positions) continue;
      const detail::Straddle st = detail::straddled_wall(c.edges[ei], fan);
      aways += st == detail::Straddle::Away;
      if (st != detail::Straddle::Hit) continue;
      ++hits;
      const detail::HBounds h = detail::enclose(c.edges, fan);
      ASSERT_LE(h.hi, CGAL::sqrt(Interval(wall.hi2)).sup()) << w.name() << " edge " << ei << " n " << n;
    }
  }
  std::printf("%ld boxes cut by one wall: %ld certain hits on it, %ld with every ray heading away\n", boxes, hits, aways);
  EXPECT_GT(hits, boxes / 10);
  EXPECT_GT(aways, boxes / 10);
}

// Where the ray from p in direction d crosses the line through a, b: its distance t and the
// position s along a→b (s in (0, 1): inside the segment). Doubles: this test's own geometry.
struct Crossing {
  double t, s;
};
std::optional<Crossing> crossing(Point2 p, Point2 d, Point2 a, Point2 b) {
  const double ex = b.x - a.x, ey = b.y - a.y;
  const double den = d.x * ey - d.y * ex;
  if (std::abs(den) < 1e-12) return std::nullopt;
  const double wx = a.x - p.x, wy = a.y - p.y;
  return Crossing{(wx * ey - wy * ex) / den, (wx * d.y - wy * d.x) / den};
}

// A strip (proofs/04 C7) bounds h only for rays that cross its gate and then its face from beyond
// the gate: random strips in every orientation, random narrow fans around them; whenever
// bound_edge calls a strip a certain hit, every sampled ray of the fan starts beyond the gate,
// crosses the gate and the face inside both, and reaches the face within the upper bound. Fans
// from inside the strip, and fans whose rays enter it through its end, get no certain hit.
TEST(Enclosure, StripBoundsOnlyRaysThatCrossItsGate) {
  Rng rng(31);
  long certain = 0, inside_refused = 0, end_refused = 0;
  const int trials = test::scaled(20000, 2000);
  for (int trial = 0; trial < trials; ++trial) {
    const double yaw = rng.uniform(-std::numbers::pi, std::numbers::pi), depth = rng.uniform(0.02, 0.2);
    const double len = rng.uniform(1, 8) * depth;
    const Point2 o{rng.uniform(-50, 50), rng.uniform(-50, 50)};
    const Point2 u{std::cos(yaw), std::sin(yaw)}, nrm{-u.y, u.x};  // along the face; its left normal
    // The face from a to b; rays come from its left, where the gate is, moved by depth along nrm.
    const Point2 a = o, b{o.x + len * u.x, o.y + len * u.y};
    std::vector<detail::EdgeData> edges;
    {
      RoundingGuard guard;
      detail::append_strips({WallStrip{{a, b, 0, 0}, depth}}, edges);
    }
    const Point2 ga{a.x + depth * nrm.x, a.y + depth * nrm.y}, gb{b.x + depth * nrm.x, b.y + depth * nrm.y};
    // A position box at a random place on the free side, beyond or inside the strip.
    const double along = rng.uniform(-0.5, 1.5) * len, off = rng.uniform(0.3, 3.0) * depth * (trial % 4 == 0 ? 0.5 : 2.0);
    const Point2 c{a.x + along * u.x + off * nrm.x, a.y + along * u.y + off * nrm.y};
    const double half = rng.uniform(0.001, 0.2) * depth;
    // Headings toward a random point of the face's line, with a narrow cone.
    const double aim = rng.uniform(-0.3, 1.3) * len;
    const Point2 target{a.x + aim * u.x, a.y + aim * u.y};
    const double phi = std::atan2(target.y - c.y, target.x - c.x), width = rng.uniform(1e-4, 0.3);
    Fan fan;
    detail::EdgeBound eb{};
    {
      RoundingGuard guard;
      fan.px = Interval(c.x - half, c.x + half);
      fan.py = Interval(c.y - half, c.y + half);
      fan.set_cone({std::cos(phi - width / 2), std::sin(phi - width / 2)}, {std::cos(phi + width / 2), std::sin(phi + width / 2)});
      if (!detail::bound_edge(edges[0], fan, eb)) continue;
    }
    ASSERT_FALSE(eb.may_meet_positions);
    // Some corner of the position box (the nearest to the face) lies short of the gate line.
    const bool inside = off - half * (std::abs(nrm.x) + std::abs(nrm.y)) < depth;
    if (!eb.certain_hit) {
      inside_refused += inside;
      end_refused += !inside && (aim < 0 || aim > len);
      continue;
    }
    ++certain;
    ASSERT_FALSE(inside) << "a fan with positions inside the strip got a certain hit";
    for (int s = 0; s < 16; ++s) {
      const Point2 p{c.x + rng.uniform(-half, half), c.y + rng.uniform(-half, half)};
      const double ph = phi + rng.uniform(-width / 2, width / 2);
      const Point2 d{std::cos(ph), std::sin(ph)};
      const auto at_gate = crossing(p, d, ga, gb), at_face = crossing(p, d, a, b);
      ASSERT_TRUE(at_gate && at_face);
      ASSERT_GT(at_gate->t, 0);
      ASSERT_GT(at_face->t, at_gate->t);
      ASSERT_GT(at_gate->s, 0);
      ASSERT_LT(at_gate->s, 1);
      ASSERT_GT(at_face->s, 0);
      ASSERT_LT(at_face->s, 1);
      ASSERT_LE(at_face->t, std::sqrt(eb.hi2) * (1 + 1e-12));
    }
  }
  std::printf("%ld certain hits checked; refused: %ld fans reaching inside the strip, %ld aimed past its ends\n", certain,
              inside_refused, end_refused);
  // About a quarter of the fans get a certain hit, a fifth reach inside, a sixth aim past an end.
  EXPECT_GT(certain, trials / 10);
  EXPECT_GT(inside_refused, trials / 40);
  EXPECT_GT(end_refused, trials / 20);
}

// A ring with every edge cut into pieces of at most `piece` metres, as a traced scan is.
Ring subdivided(const Ring& r, double piece) {
  Ring out;
  for (std::size_t v = 0; v < r.size(); ++v) {
    const Point2 a = r[v], b = r[(v + 1) % r.size()];
    const int parts = std::max(1, static_cast<int>(std::ceil(std::hypot(b.x - a.x, b.y - a.y) / piece)));
    for (int s = 0; s < parts; ++s) out.push_back({a.x + (b.x - a.x) * s / parts, a.y + (b.y - a.y) * s / parts});
  }
  return out;
}

// Chains of short edges (proofs/03 E9): in a room whose walls and pillar are traced in 5 cm edges,
// and on the lab's scan, every chain bound holds at sample poses of its voxel, the enclosure uses
// the least of them, and rays at the pillar are bounded by the pillar, not by the wall behind it.
TEST(Enclosure, ChainsOfShortEdges) {
  // A notch 0.4 m wide and 0.5 m deep in the top wall, and a cup (a U-shaped pillar open to the
  // south, its cavity 0.4 m wide centred at (1, 2)). From inside the cavity, looking out past its
  // inner wall, the ring from that wall around the cup's outside runs from the sensor's right to
  // its left behind it: a chain but for its vertices behind the sensor (the "ahead" test).
  const Workspace room = Workspace::from_rings(
      {subdivided({{0, 0}, {6, 0}, {6, 4}, {3.2, 4}, {3.2, 4.5}, {2.8, 4.5}, {2.8, 4}, {0, 4}}, 0.05),
       subdivided({{2.8, 1.8}, {2.8, 2.2}, {3.2, 2.2}, {3.2, 1.8}}, 0.05),
       subdivided({{0.7, 1.8}, {0.7, 2.3}, {1.3, 2.3}, {1.3, 1.8}, {1.2, 1.8}, {1.2, 2.2}, {0.8, 2.2}, {0.8, 1.8}}, 0.05)});
  const Workspace lab = read_poly(test::map_path("lab_lidar.poly"));
  long fans = 0, chained = 0, only_chains = 0, samples = 0, pillar = 0;
  for (const Workspace* w : {&room, &lab}) {
    const RayShooter shooter(*w);
    std::vector<detail::EdgeData> edges;
    {
      RoundingGuard g;
      edges = detail::make_edge_data(*w);
    }
    std::map<int, Grid> grids;
    Rng rng(w == &room ? 21 : 22);
    for (int trial = 0; trial < test::scaled(1500, 100); ++trial) {
      const int n = std::array{128, 256, 512, 1024}[rng.next() % 4];
      const Grid& grid = grids.try_emplace(n, w->bbox(), n).first->second;
      // Aim at a random vertex, at the pillar's centre, out of the notch, or out of the cup past
      // one of its inner walls.
      const int kind = w == &room ? trial % 6 : 5;
      const bool at_pillar = kind < 2, in_notch = kind == 2, in_cup = kind == 3 || kind == 4;
      const Point2 p = in_notch ? Point2{rng.uniform(2.81, 3.19), rng.uniform(4.01, 4.49)}
                       : in_cup ? Point2{rng.uniform(0.81, 1.19), rng.uniform(1.81, 2.19)}
                                : test::random_point_in(*w, rng);
      const Point2 v = at_pillar  ? Point2{3.0, 2.0}
                       : in_notch ? Point2{p.x + rng.uniform(-0.5, 0.5), 0.0}
                       : in_cup   ? Point2{kind == 3 ? 0.8 : 1.2, 1.8}
                                  : w->edges()[rng.next() % w->edges().size()].a;
      const double turn = rng.uniform(-3, 3);
      const double phi = std::atan2(v.y - p.y, v.x - p.x) + rng.uniform(-0.02, 0.02);
      const Pose<double> q{p.x, p.y, wrap_angle(phi - turn)};
      const Motion<double> g{0, 0, turn};
      const int i = grid.cell_x(q.x), j = grid.cell_y(q.y), k = grid.cell_theta(q.theta);
      const HeadingTable t = make_heading_table(n, 0, 0, turn, 0.0);
      double least = std::numeric_limits<double>::infinity();
      bool certain = false;
      detail::HBounds h;
      Fan fan;
      {
        RoundingGuard guard;
        fan = detail::make_fan(t, Interval(grid.x_lo(i), grid.x_hi(i + 1)), Interval(grid.y_lo(j), grid.y_hi(j + 1)), k, k, 0.0);
        detail::ChainMemo memo;
        memo.begin(edges.size(), fan);
        for (std::uint32_t e = 0; e < edges.size(); ++e) {
          detail::EdgeBound b;
          if (!detail::bound_edge(edges[e], fan, b)) continue;
          certain = certain || b.certain_hit;
          if (!b.certain_hit) least = std::min(least, detail::chain_hit2(edges, e, fan, memo));
        }
        h = detail::enclose(edges, fan);
        if (std::isfinite(least)) ASSERT_LE(h.hi, CGAL::sqrt(Interval(least)).sup()) << "the enclosure ignores a chain";
      }
      ++fans;
      if (!std::isfinite(least)) continue;
      ++chained;
      only_chains += !certain;
      const double bound = std::sqrt(least);
      const double x0 = grid.x_at(i), x1 = grid.x_at(i + 1), y0 = grid.y_at(j), y1 = grid.y_at(j + 1);
      const double t0 = grid.theta_at(k), t1 = grid.theta_at(k + 1);
      for (int s = 0; s < 64; ++s) {
        auto coord = [&](double lo, double hi) {
          const double u = rng.uniform();
          return u < 0.15 ? lo : u > 0.85 ? std::nextafter(hi, lo) : rng.uniform(lo, hi);
        };
        const Pose<double> r{coord(x0, x1), coord(y0, y1), coord(t0, t1)};
        if (w->locate({r.x, r.y}) != Location::Inside) continue;
        const Pose<double> sensor = compose(r, g);
        const double hv = shooter.h(sensor.x, sensor.y, sensor.theta);
        ++samples;
        ASSERT_LE(hv, bound * (1 + 1e-12) + 1e-12) << "a chain bound below h: pose " << r.x << " " << r.y << " " << r.theta
                                                   << " n " << n;
      }
      // The pillar's near face is at most 0.4 m + a voxel from its centre; the wall behind is 2.8 m on.
      if (at_pillar && std::hypot(3.0 - p.x, 2.0 - p.y) > 0.5) {
        ++pillar;
        EXPECT_LT(h.hi, std::hypot(3.0 - p.x, 2.0 - p.y) + 0.3) << "n " << n << " at " << p.x << " " << p.y;
      }
    }
  }
  std::printf("%ld fans, %ld with a chain (%ld with no single edge certainly hit), %ld sample poses, %ld at the pillar\n",
              fans, chained, only_chains, samples, pillar);
  EXPECT_GT(only_chains, fans / 2);
  EXPECT_GT(pillar, test::scaled(1500, 100) / 5);
}

}  // namespace
}  // namespace fdml
