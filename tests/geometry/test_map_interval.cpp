// Map intervals: conservative offsets of polygons and occupancy grids traced on pixel edges.
#include <gtest/gtest.h>

#include <tuple>

#include <algorithm>
#include <cmath>
#include <map>

#include "fdml/error.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "geometry/pixel_rings.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

double boundary_distance(const Workspace& w, Point2 p) {
  double best = INFINITY;
  for (const Edge& e : w.edges()) {
    const double ex = e.b.x - e.a.x, ey = e.b.y - e.a.y;
    const double t = std::clamp(((p.x - e.a.x) * ex + (p.y - e.a.y) * ey) / (ex * ex + ey * ey), 0.0, 1.0);
    best = std::min(best, std::hypot(p.x - e.a.x - t * ex, p.y - e.a.y - t * ey));
  }
  return best;
}

TEST(MapInterval, OffsetContainsErosionAndDilation) {
  // Property: W⁻ ⊆ W ⊖ B(δ) and W ⊕ B(δ) ⊆ W⁺, sampled densely near the walls, where it matters.
  Rng rng(5);
  int checked_inner = 0, checked_outer = 0;
  for (const Workspace& w : test::test_scenes()) {
    const double size = std::max(w.bbox().width(), w.bbox().height());
    for (double delta : {0.004 * size, 0.02 * size}) {
      const MapInterval m = offset_map(w, delta);
      ASSERT_FALSE(m.exact());
      EXPECT_LT(m.inner().area(), w.area());
      EXPECT_GT(m.outer().area(), w.area());
      for (int t = 0; t < 4000; ++t) {
        const Edge& e = w.edges()[rng.next() % w.edges().size()];
        const double s = rng.uniform(0, 1), r = rng.uniform(0, 3 * delta), a = rng.uniform(0, 2 * M_PI);
        const Point2 p{e.a.x + s * (e.b.x - e.a.x) + r * std::cos(a), e.a.y + s * (e.b.y - e.a.y) + r * std::sin(a)};
        const double d = boundary_distance(w, p);
        const Location in_w = w.locate(p);
        if (m.inner().locate(p) != Location::Outside) {
          ++checked_inner;
          EXPECT_NE(in_w, Location::Outside) << w.name() << " W⁻ point outside W";
          EXPECT_GE(d, delta) << w.name() << " W⁻ point closer than δ to a wall";
        }
        if (in_w != Location::Outside || d <= delta) {
          ++checked_outer;
          EXPECT_NE(m.outer().locate(p), Location::Outside) << w.name() << " point of W ⊕ δ outside W⁺";
        }
      }
    }
  }
  EXPECT_GT(checked_inner, 5000);
  EXPECT_GT(checked_outer, 20000);
}

TEST(MapInterval, OffsetIsTightToAFewPixels) {
  // Pixels of δ/4 plus one pixel of simplification: W⁻ reaches within δ + 3 pixels of each wall.
  const Workspace w = read_poly(test::map_path("square_room_2m.poly"));
  const double delta = 0.05, pixel = delta / 4;
  const MapInterval m = offset_map(w, delta);
  const BBox2 bi = m.inner().bbox(), bo = m.outer().bbox();
  EXPECT_LE(bi.xmin - w.bbox().xmin, delta + 3 * pixel);
  EXPECT_GE(bi.xmin - w.bbox().xmin, delta);
  EXPECT_LE(w.bbox().xmin - bo.xmin, delta + 3 * pixel);
  EXPECT_GE(w.bbox().xmin - bo.xmin, delta);
  // A square stays a square: simplification leaves 4 corners inside (convex corners are exact
  // for erosion) and a rounded outline outside.
  EXPECT_EQ(m.inner().rings().front().size(), 4u);
}

TEST(MapInterval, BadTolerances) {
  const Workspace w = read_poly(test::map_path("square_room_2m.poly"));
  EXPECT_THROW(offset_map(w, -1), InvalidWorkspace);
  EXPECT_THROW(offset_map(w, NAN), InvalidWorkspace);
  EXPECT_TRUE(offset_map(w, 0).exact());
  try {
    offset_map(w, 5);  // the room is 2 m wide
    FAIL();
  } catch (const InvalidWorkspace& e) {
    EXPECT_NE(std::string(e.what()).find("no certainly-free space"), std::string::npos) << e.what();
  }
}

// A rectangle of 40 × 30 pixels with a one-pixel occupied frame, two 3 × 3 occupied pillars and,
// optionally, a band of unknown pixels along the inside of the frame.
OccupancyGrid pillar_room(bool band) {
  OccupancyGrid g;
  g.width = 40;
  g.height = 30;
  g.resolution = 0.25;
  g.origin_x = -3.0;
  g.origin_y = 2.0;
  g.cells.assign(40 * 30, Occupancy::Free);
  for (int r = 0; r < 30; ++r)
    for (int c = 0; c < 40; ++c) {
      Occupancy& v = g.cells[r * 40 + c];
      if (r == 0 || c == 0 || r == 29 || c == 39) v = Occupancy::Occupied;
      else if (band && (r == 1 || c == 1 || r == 28 || c == 38)) v = Occupancy::Unknown;
      if ((r >= 10 && r < 13 && c >= 10 && c < 13) || (r >= 20 && r < 23 && c >= 25 && c < 28)) v = Occupancy::Occupied;
    }
  return g;
}

std::vector<Point2> sorted(Ring r) {
  std::sort(r.begin(), r.end(), [](Point2 a, Point2 b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  return r;
}

// Axis-aligned rectangle of columns [c0, c1) and rows [r0, r1) of the image, in metres.
std::vector<Point2> rect(const OccupancyGrid& g, int c0, int c1, int r0, int r1) {
  auto x = [&](int c) { return g.origin_x + c * g.resolution; };
  auto y = [&](int r) { return g.origin_y + (g.height - r) * g.resolution; };  // row r's top edge
  return sorted({{x(c0), y(r1)}, {x(c1), y(r1)}, {x(c1), y(r0)}, {x(c0), y(r0)}});
}

TEST(MapInterval, OccupancyPolygonMatchesPixelEdgesExactly) {
  const OccupancyGrid g = pillar_room(false);
  const MapInterval m = occupancy_to_map(g);
  // Without unknown pixels W⁻ is the free pixels, on their edges (top row = largest y), and W⁺
  // reaches one pixel into every occupied pixel that touches them: a wall face may lie anywhere
  // inside those (map_server's meaning).
  auto check = [&](const Workspace& w, std::vector<Point2> outer, std::vector<Point2> hole0, std::vector<Point2> hole1,
                   double area) {
    ASSERT_EQ(w.rings().size(), 3u);
    EXPECT_EQ(sorted(w.rings()[0]), outer);
    std::vector<std::vector<Point2>> holes{sorted(w.rings()[1]), sorted(w.rings()[2])};
    std::sort(holes.begin(), holes.end(), [](const auto& a, const auto& b) { return a[0].x < b[0].x; });
    EXPECT_EQ(holes[0], hole0);
    EXPECT_EQ(holes[1], hole1);
    EXPECT_DOUBLE_EQ(w.area(), area);
  };
  check(m.inner(), rect(g, 1, 39, 1, 29), rect(g, 10, 13, 10, 13), rect(g, 25, 28, 20, 23), (38 * 28 - 18) * 0.0625);
  // W⁺'s holes are the pillars' centre pixels, which the outward simplification halves.
  ASSERT_EQ(m.outer().rings().size(), 3u);
  EXPECT_EQ(sorted(m.outer().rings()[0]), rect(g, 0, 40, 0, 30));
  EXPECT_DOUBLE_EQ(m.outer().area(), (40 * 30 - 1) * 0.0625);
  EXPECT_GT(m.nominal().area(), m.inner().area());
  EXPECT_LT(m.nominal().area(), m.outer().area());
}

// Walls that are not axis-aligned (a round pillar, a diagonal wall): W⁻ is still the free pixels
// exactly, staircases and all. Cutting their corners, as W⁺'s simplification fills its own, would
// lower every lower bound of h near such walls by up to a pixel.
TEST(MapInterval, CertainlyFreeSpaceKeepsEveryFreePixelOfCurvedAndDiagonalWalls) {
  OccupancyGrid g;
  g.width = 48;
  g.height = 36;
  g.resolution = 0.05;
  g.origin_x = 101.3;
  g.origin_y = -7.9;
  g.cells.assign(static_cast<std::size_t>(g.width) * g.height, Occupancy::Free);
  std::size_t free = 0;
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c) {
      const bool frame = r == 0 || c == 0 || r == g.height - 1 || c == g.width - 1;
      const bool pillar = std::hypot(c + 0.5 - 15, r + 0.5 - 18) < 6.3;
      const bool diagonal = c > 26 && std::abs((c - 26) - (r - 4)) <= 1 && r < 26;
      const bool occupied = frame || pillar || diagonal;
      g.cells[static_cast<std::size_t>(r) * g.width + c] = occupied ? Occupancy::Occupied : Occupancy::Free;
      free += !occupied;
    }
  const MapInterval m = occupancy_to_map(g);
  EXPECT_NEAR(m.inner().area(), static_cast<double>(free) * g.resolution * g.resolution, 1e-9);
  int inside = 0;
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c)
      if (g.at(c, r) == Occupancy::Free) {
        const Point2 centre{g.origin_x + (c + 0.5) * g.resolution, g.origin_y + (g.height - r - 0.5) * g.resolution};
        inside += m.inner().locate(centre) == Location::Inside;
      }
  EXPECT_EQ(static_cast<std::size_t>(inside), free);
  // The rings have every staircase step: far more vertices than a simplified outline would.
  std::size_t vertices = 0;
  for (const Ring& ring : m.inner().rings()) vertices += ring.size();
  EXPECT_GT(vertices, m.outer().edges().size() + 20);
}

TEST(MapInterval, UnknownPixelsLieBetweenInnerAndOuter) {
  const OccupancyGrid g = pillar_room(true);
  const MapInterval m = occupancy_to_map(g);
  EXPECT_EQ(sorted(m.inner().rings()[0]), rect(g, 2, 38, 2, 28));
  EXPECT_EQ(sorted(m.outer().rings()[0]), rect(g, 0, 40, 0, 30));
  EXPECT_DOUBLE_EQ(m.outer().area() - m.inner().area(), ((40 * 30 - 1) - (36 * 26 - 18)) * 0.0625);
  // The robot stands on the free pixels (918) and in front of the pillars' faces (16 pixels),
  // never on the unknown band, nor in the walls behind it.
  ASSERT_NE(m.positions(), nullptr);
  const PixelRaster& r = *m.positions();
  EXPECT_EQ(std::count(r.on.begin(), r.on.end(), 1), 918 + 16);
  auto on_at = [&](double x, double y) {  // the raster pixel holding the point (x, y)
    return r.at(static_cast<int>(std::floor((x - r.origin_x) / r.resolution)),
                static_cast<int>(std::floor((y - r.origin_y) / r.resolution)));
  };
  auto centre = [&](int col, int row) {
    return std::pair{g.origin_x + (col + 0.5) * g.resolution, g.origin_y + (g.height - row - 0.5) * g.resolution};
  };
  for (const auto& [col, row, on] : {std::tuple{5, 5, true}, {1, 5, false}, {0, 5, false}, {10, 10, true}, {11, 11, false}}) {
    const auto [x, y] = centre(col, row);
    EXPECT_EQ(on_at(x, y), on) << col << " " << row;
  }
  EXPECT_NE(m.positions_note().find("unknown pixels hold no position"), std::string::npos);
}

TEST(MapInterval, OccupancySeedAndErrors) {
  OccupancyGrid g = pillar_room(false);
  // Wall off a small free closet in the corner: the largest component is the default, a seed
  // picks the closet.
  for (int r = 1; r < 5; ++r) g.cells[r * 40 + 5] = Occupancy::Occupied;
  for (int c = 1; c < 6; ++c) g.cells[5 * 40 + c] = Occupancy::Occupied;
  EXPECT_GT(occupancy_to_map(g).inner().area(), 200 * 0.0625);
  OccupancyOptions o;
  o.seed = Point2{g.origin_x + 2.5 * g.resolution, g.origin_y + (g.height - 2.5) * g.resolution};
  EXPECT_DOUBLE_EQ(occupancy_to_map(g, o).inner().area(), 16 * 0.0625);
  o.seed = Point2{g.origin_x + 0.5 * g.resolution, g.origin_y + 0.5 * g.resolution};  // the frame
  EXPECT_THROW(occupancy_to_map(g, o), InvalidWorkspace);
  std::fill(g.cells.begin(), g.cells.end(), Occupancy::Occupied);
  EXPECT_THROW(occupancy_to_map(g), InvalidWorkspace);
  // A grid whose tracing would not fit in memory is refused before anything is allocated.
  OccupancyGrid huge;
  huge.width = 8000;
  huge.height = 6000;
  huge.name = "huge.yaml";
  huge.resolution = 0.05;
  huge.cells.assign(static_cast<std::size_t>(huge.width) * huge.height, Occupancy::Free);
  try {
    occupancy_to_map(huge);
    ADD_FAILURE() << "no error";
  } catch (const ResourceLimit& e) {
    EXPECT_NE(std::string(e.what()).find("huge.yaml: an occupancy grid of 8000 x 6000 pixels needs about"), std::string::npos)
        << e.what();
    EXPECT_EQ(e.exit_code(), 5);
  }
}

// Components against a plain flood fill, on random masks from sparse specks to mazes and on
// masks one pixel wide or high: the same pixels together, the same sizes, numbered in the order of
// each component's first pixel row by row (what the maps' "largest" and "holding the seed" use).
TEST(PixelRings, ComponentsMatchAFloodFill) {
  Rng rng(21);
  int trials = 0;
  for (const auto neighbours : {detail::Neighbours::Four, detail::Neighbours::Eight})
    for (int trial = 0; trial < 150; ++trial, ++trials) {
      const int w = trial % 10 == 0 ? 1 : 1 + static_cast<int>(rng.next() % 60);
      const int h = trial % 10 == 5 ? 1 : 1 + static_cast<int>(rng.next() % 60);
      const double density = rng.uniform(0.05, 0.95);
      detail::PixelMask m(w, h);
      for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) m.set(i, j, rng.uniform(0, 1) < density);
      std::vector<std::size_t> sizes;
      const std::vector<int> label = detail::label_components(m, sizes, neighbours);
      const int reach = neighbours == detail::Neighbours::Four ? 4 : 8;
      const int di[8] = {-1, 1, 0, 0, -1, 1, -1, 1}, dj[8] = {0, 0, -1, 1, -1, -1, 1, 1};
      std::vector<int> want(m.on.size(), -1);
      std::vector<std::size_t> want_sizes;
      for (int sj = 0; sj < h; ++sj)
        for (int si = 0; si < w; ++si) {
          if (!m.at(si, sj) || want[static_cast<std::size_t>(sj) * w + si] >= 0) continue;
          const int id = static_cast<int>(want_sizes.size());
          want_sizes.push_back(0);
          std::vector<std::pair<int, int>> todo{{si, sj}};
          want[static_cast<std::size_t>(sj) * w + si] = id;
          while (!todo.empty()) {
            const auto [i, j] = todo.back();
            todo.pop_back();
            ++want_sizes.back();
            for (int k = 0; k < reach; ++k)
              if (m.at(i + di[k], j + dj[k]) && want[static_cast<std::size_t>(j + dj[k]) * w + i + di[k]] < 0) {
                want[static_cast<std::size_t>(j + dj[k]) * w + i + di[k]] = id;
                todo.push_back({i + di[k], j + dj[k]});
              }
          }
        }
      ASSERT_EQ(label, want) << "trial " << trial << ", " << w << " x " << h;
      ASSERT_EQ(sizes, want_sizes) << "trial " << trial;
    }
  EXPECT_EQ(trials, 300);
}

// The boundary of a well-composed set, traced from a table of all its boundary edges by start
// vertex: a ring of vertices (collinear ones kept) per cycle, cycles in the order of their first
// edge (pixels row by row; sides bottom, right, top, left).
std::vector<detail::IRing> rings_from_edge_table(const detail::PixelMask& m) {
  std::vector<std::pair<detail::IPoint, detail::IPoint>> edges;
  for (int j = 0; j < m.height; ++j)
    for (int i = 0; i < m.width; ++i) {
      if (!m.at(i, j)) continue;
      if (!m.at(i, j - 1)) edges.push_back({{i, j}, {i + 1, j}});
      if (!m.at(i + 1, j)) edges.push_back({{i + 1, j}, {i + 1, j + 1}});
      if (!m.at(i, j + 1)) edges.push_back({{i + 1, j + 1}, {i, j + 1}});
      if (!m.at(i - 1, j)) edges.push_back({{i, j + 1}, {i, j}});
    }
  std::map<std::pair<std::int64_t, std::int64_t>, std::size_t> from;
  for (std::size_t e = 0; e < edges.size(); ++e) from[{edges[e].first.x, edges[e].first.y}] = e;
  std::vector<char> used(edges.size(), 0);
  std::vector<detail::IRing> rings;
  for (std::size_t s = 0; s < edges.size(); ++s) {
    if (used[s]) continue;
    detail::IRing ring;
    for (std::size_t e = s; !used[e]; e = from.at({edges[e].second.x, edges[e].second.y})) {
      used[e] = 1;
      ring.push_back(edges[e].first);
    }
    rings.push_back(ring);
  }
  return rings;
}

// trace_rings on random well-composed masks (specks, blobs with holes, mazes, masks one pixel
// wide, several components): the same rings as the edge table's, less their collinear vertices,
// outer rings (counter-clockwise) first.
TEST(PixelRings, TracedRingsAreTheBoundaryEdgesCycles) {
  Rng rng(31);
  int rings_compared = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const int w = trial % 10 == 0 ? 1 : 1 + static_cast<int>(rng.next() % 50);
    const int h = trial % 10 == 5 ? 1 : 1 + static_cast<int>(rng.next() % 50);
    detail::PixelMask m(w, h);
    const double density = rng.uniform(0.05, 0.95);
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i) m.set(i, j, rng.uniform(0, 1) < density);
    detail::make_well_composed(m, trial % 2 ? detail::Bias::Grow : detail::Bias::Shrink);
    if (m.count() == 0) continue;
    std::vector<detail::IRing> want = rings_from_edge_table(m);
    for (detail::IRing& r : want) {
      detail::IRing kept;
      for (std::size_t v = 0; v < r.size(); ++v) {
        const detail::IPoint a = r[(v + r.size() - 1) % r.size()], b = r[v], c = r[(v + 1) % r.size()];
        if ((b.x - a.x) * (c.y - b.y) != (b.y - a.y) * (c.x - b.x)) kept.push_back(b);
      }
      r = kept;
    }
    auto twice_area = [](const detail::IRing& r) {
      std::int64_t s = 0;
      for (std::size_t i = 0; i < r.size(); ++i) s += r[i].x * r[(i + 1) % r.size()].y - r[i].y * r[(i + 1) % r.size()].x;
      return s;
    };
    std::stable_partition(want.begin(), want.end(), [&](const detail::IRing& r) { return twice_area(r) > 0; });
    const std::vector<detail::IRing> got = detail::trace_rings(m);
    ASSERT_EQ(got, want) << "trial " << trial << ", " << w << " x " << h;
    ASSERT_GT(twice_area(got.front()), 0);
    rings_compared += static_cast<int>(got.size());
  }
  EXPECT_GT(rings_compared, 1000);
}

TEST(PixelRings, SimplificationIsOneSidedAndBounded) {
  // Random blobs: the simplified Shrink polygon lies inside the pixel set, the Grow one contains
  // it, and both stay within one pixel of the pixel boundary.
  Rng rng(9);
  for (int trial = 0; trial < 40; ++trial) {
    detail::PixelMask m(48, 48);
    const double cx = rng.uniform(18, 30), cy = rng.uniform(18, 30), r0 = rng.uniform(8, 16);
    const double a1 = rng.uniform(0, 0.4), f = static_cast<double>(2 + rng.next() % 5);
    for (int j = 0; j < 48; ++j)
      for (int i = 0; i < 48; ++i) {
        const double ang = std::atan2(j + 0.5 - cy, i + 0.5 - cx);
        m.set(i, j, std::hypot(i + 0.5 - cx, j + 0.5 - cy) < r0 * (1 + a1 * std::sin(f * ang)) && rng.uniform(0, 1) > 0.03);
      }
    for (const detail::Bias bias : {detail::Bias::Shrink, detail::Bias::Grow}) {
      detail::PixelMask s = m;
      detail::make_well_composed(s, bias);
      std::vector<std::size_t> sizes;
      const auto labels = detail::label_components(s, sizes);
      detail::keep_component(s, labels, static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin()));
      auto rings = detail::trace_rings(s);
      const std::size_t before = rings[0].size();
      detail::simplify_rings(rings, bias, 1);
      EXPECT_LE(rings[0].size(), before);
      std::vector<Ring> real;
      for (const auto& r : rings) {
        Ring q;
        for (const auto& p : r) q.push_back({static_cast<double>(p.x), static_cast<double>(p.y)});
        real.push_back(q);
      }
      const Workspace w = Workspace::from_rings(real);  // still a valid polygon with holes
      for (int j = 0; j < 48; ++j)
        for (int i = 0; i < 48; ++i) {
          const Location l = w.locate({i + 0.5, j + 0.5});
          if (bias == detail::Bias::Shrink && l != Location::Outside) EXPECT_TRUE(s.at(i, j)) << i << "," << j;
          if (bias == detail::Bias::Grow && s.at(i, j)) EXPECT_NE(l, Location::Outside) << i << "," << j;
        }
    }
  }
}

}  // namespace
}  // namespace fdml

namespace fdml {
namespace {

// The worlds that benchmarks read occupancy grids against lie between W⁻ and W⁺ (proofs/04 C6)
// and put a face inside every occupied pixel they reach into, never clearing one.
// 30 × 20 pixels of 0.1 m: a frame, a wall one pixel thick free on both sides (column 15, rows
// 0-14: x in [1.5, 1.6] m from the origin), a speckle (column 5, row 10) and a band of unknown pixels.
OccupancyGrid thin_wall_room() {
  OccupancyGrid g;
  g.width = 30;
  g.height = 20;
  g.resolution = 0.1;
  g.origin_x = -7;
  g.origin_y = 2;
  g.name = "walls";
  g.cells.assign(600, Occupancy::Free);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 30; ++c) {
      Occupancy& v = g.cells[r * 30 + c];
      if (r == 0 || c == 0 || r == 19 || c == 29) v = Occupancy::Occupied;
      if (c == 15 && r < 15) v = Occupancy::Occupied;
      if (c == 5 && r == 10) v = Occupancy::Occupied;
      if (c >= 22 && r >= 5 && r < 8) v = Occupancy::Unknown;
    }
  return g;
}

TEST(MapInterval, TheNominalMapKeepsWallsOnePixelThickAndSpeckles) {
  const OccupancyGrid g = thin_wall_room();
  const MapInterval m = occupancy_to_map(g);
  const RayShooter nominal(m.nominal());
  Rng rng(5);
  for (int s = 0; s < 200; ++s) {
    // Half a pixel of growth from each side would clear the wall; it stays whole, faces on its edges.
    const double y = g.origin_y + 0.55 + rng.uniform(0, 1.3);
    EXPECT_NEAR(nominal.h(g.origin_x + 1.45, y, 0), 0.05, 1e-9) << y;
    EXPECT_NEAR(nominal.h(g.origin_x + 1.65, y, M_PI), 0.05, 1e-9) << y;
    // The speckle, x in [0.5, 0.6] and y in [0.9, 1.0] m: rays across it stop at its edge.
    const double ys = g.origin_y + 0.9 + rng.uniform(0.001, 0.099);
    EXPECT_NEAR(nominal.h(g.origin_x + 0.25, ys, 0), 0.25, 1e-9) << ys;
  }
  // The frame's inner faces stay mid-pixel: walls two sides can see only from one side.
  EXPECT_NEAR(nominal.h(g.origin_x + 0.75, g.origin_y + 0.55, M_PI), 0.7, 1e-9);
  for (int s = 0; s < 4000; ++s) {
    const Point2 p{rng.uniform(g.origin_x, g.origin_x + 3), rng.uniform(g.origin_y, g.origin_y + 2)};
    if (m.inner().locate(p) == Location::Inside) EXPECT_NE(m.nominal().locate(p), Location::Outside) << p.x << " " << p.y;
    if (m.nominal().locate(p) == Location::Inside) EXPECT_NE(m.outer().locate(p), Location::Outside) << p.x << " " << p.y;
  }
}

TEST(OccupancyWorld, LiesBetweenInnerAndOuterAndKeepsEveryObstacle) {
  const OccupancyGrid g = thin_wall_room();
  const MapInterval m = occupancy_to_map(g);
  const Point2 at{g.origin_x + 1.05, g.origin_y + 1.05};
  Rng rng(3);
  double previous = 0;
  for (int q = 0; q < 4; ++q) {
    const Workspace w = occupancy_world(g, q, at);
    EXPECT_GT(w.area(), previous);  // each quarter grows the world
    previous = w.area();
    for (int s = 0; s < 4000; ++s) {
      const Point2 p{rng.uniform(g.origin_x, g.origin_x + 3), rng.uniform(g.origin_y, g.origin_y + 2)};
      const Location in_world = w.locate(p);
      if (m.inner().locate(p) == Location::Inside) EXPECT_NE(in_world, Location::Outside) << q << " " << p.x << " " << p.y;
      if (in_world == Location::Inside) EXPECT_NE(m.outer().locate(p), Location::Outside) << q << " " << p.x << " " << p.y;
    }
    // The one-pixel wall stays: a ray across it from the free pixel before it ends inside it.
    const RayShooter shooter(w);
    for (int s = 0; s < 200; ++s) {
      const double y = g.origin_y + 0.55 + rng.uniform(0, 1.3);
      EXPECT_LE(shooter.h(g.origin_x + 1.45, y, 0), 0.15 + 1e-9) << q << " " << y;
    }
  }
  EXPECT_THROW(occupancy_world(g, 4, at), InvalidWorkspace);
  EXPECT_THROW(occupancy_world(g, 1, {g.origin_x + 0.05, g.origin_y + 0.05}), InvalidWorkspace);  // an occupied pixel
}

TEST(Campus, HasAHundredPlansAndTwentyFiveThousandEdgesDeterministically) {
  const Workspace a = generate_campus(5);
  EXPECT_GE(a.edges().size(), 25000u);
  EXPECT_GT(a.rings().size(), 1000u);  // furniture and walls are holes
  const BBox2& b = a.bbox();
  EXPECT_NEAR(b.width(), 10 * 24 + 9 * 12, 1.0);
  EXPECT_NEAR(b.height(), 10 * 24 + 9 * 12, 1.0);
  const Workspace again = generate_campus(5);
  EXPECT_EQ(again.rings(), a.rings());
  EXPECT_NE(generate_campus(6).rings(), a.rings());
  CampusOptions small;
  small.columns = 2;
  small.rows = 1;
  EXPECT_LT(generate_campus(5, small).edges().size(), a.edges().size() / 10);
  small.columns = 0;
  EXPECT_THROW(generate_campus(5, small), InvalidWorkspace);
}

}  // namespace
}  // namespace fdml
