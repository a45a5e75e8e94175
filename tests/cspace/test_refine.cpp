// Adaptive refinement against the dense per-voxel classification (DESIGN §3, "Adaptive = dense").
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <numbers>

#include "cspace/refine.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/io/map.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

struct Case {
  std::string name;
  std::vector<Motion<double>> motions;
  double tolerance;
  int max_outliers = 0;
  double motion_tol_xy = 0, motion_tol_theta = 0;
};

std::vector<Case> cases() {
  const double q = std::numbers::pi / 4;
  return {
      {"one reading", {{0, 0, 0}}, 0.02},
      {"three rotations", {{0, 0, 0}, {0, 0, q}, {0, 0, 2 * q}}, 0.01},
      {"six rotations", {{0, 0, 0}, {0, 0, q}, {0, 0, 2 * q}, {0, 0, 3 * q}, {0, 0, 4 * q}, {0, 0, 5 * q}}, 0.0},
      {"translations", {{0, 0, 0}, {0.1, 0, q}, {0.1, 0.05, 3 * q}, {-0.05, 0.1, -q}}, 0.02},
      {"outlier allowed", {{0, 0, 0}, {0, 0, q}, {0, 0, 2 * q}, {0, 0, 3 * q}}, 0.01, 1},
      {"motion tolerance", {{0, 0, 0}, {0.1, 0, q}, {0, 0, 2 * q}}, 0.01, 0, 0.01, 0.01},
  };
}

// Scene `s` and case `c` run together in a full run; in a reduced one, one pair in three, chosen
// so that every case still runs on some scene.
bool in_reduced_run(std::size_t s, std::size_t c) { return !test::reduced() || (s + c) % 3 == 0; }

bool subset(const VoxelCloud& a, const VoxelCloud& b) {
  return std::includes(b.keys().begin(), b.keys().end(), a.keys().begin(), a.keys().end());
}

TEST(Refine, AdaptiveEqualsDenseWithoutPruningAndIsASubsetWithIt) {
  std::vector<Workspace> ws;
  for (const char* f : {"lab_lidar.poly", "checkpoint.poly", "scene01.poly"}) ws.push_back(read_poly(test::map_path(f)));
  SceneOptions holes;
  holes.vertices = 24;
  holes.holes = 3;
  ws.push_back(generate_scene(21, holes));
  long consistent_checked = 0, comparisons = 0;
  const std::vector<Case> cs = cases();
  for (std::size_t si = 0; si < ws.size(); ++si) {
    const Workspace& w = ws[si];
    const Localizer L(w);
    const RayShooter shooter(w);
    Rng rng(99);
    for (std::size_t ci = 0; ci < cs.size(); ++ci) {
      if (!in_reduced_run(si, ci)) continue;
      const Case& c = cs[ci];
      for (int n : test::reduced() ? std::vector<int>{16} : std::vector<int>{24, 32}) {
        const Point2 p = test::random_point_in(w, rng);
        const Pose<double> truth{p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
        std::vector<Measurement> ms;
        for (const Motion<double>& g : c.motions) {
          Measurement m;
          m.motion = g;
          const Pose<double> s = compose(truth, g);
          if (w.locate({s.x, s.y}) != Location::Inside) continue;
          m.distance = shooter.h(s.x, s.y, s.theta) + rng.uniform(-c.tolerance, c.tolerance);
          if (m.distance <= 0) continue;
          ms.push_back(m);
        }
        if (ms.empty()) continue;
        LocalizeOptions o;
        o.resolution = n;
        o.tolerance = c.tolerance;
        o.max_outliers = c.max_outliers;
        o.motion_tolerance_xy = c.motion_tol_xy;
        o.motion_tolerance_theta = c.motion_tol_theta;
        o.prune_edges = false;
        o.polish = 1;  // the plain classification, which the dense one must equal
        const VoxelCloud dense = L.classify_dense(ms, o);
        const VoxelCloud unpruned = L.localize(ms, o).cloud;
        o.prune_edges = true;
        const VoxelCloud pruned = L.localize(ms, o).cloud;
        o.polish = LocalizeOptions{}.polish;
        const VoxelCloud polished = L.localize(ms, o).cloud;
        ++comparisons;
        ASSERT_EQ(unpruned.keys(), dense.keys()) << w.name() << " / " << c.name << " n=" << n;
        ASSERT_TRUE(subset(pruned, dense)) << w.name() << " / " << c.name << " n=" << n;
        ASSERT_TRUE(subset(polished, pruned)) << w.name() << " / " << c.name << " n=" << n;
        // Every voxel that holds a consistent pose is in both clouds: the truth, and samples
        // drawn inside the dense cloud's voxels.
        const Grid grid(w.bbox(), n);
        std::vector<Pose<double>> probes{truth};
        for (int s = 0; s < test::scaled(1000, 200) && !dense.empty(); ++s) {
          const VoxelIndex v = VoxelCloud::index_of(dense.keys()[rng.next() % dense.size()]);
          probes.push_back({grid.x_at(v.i + rng.uniform()), grid.y_at(v.j + rng.uniform()),
                            grid.theta_at(v.k + rng.uniform())});
        }
        for (const Pose<double>& q : probes) {
          if (w.locate({q.x, q.y}) != Location::Inside) continue;
          int bad = 0;
          bool valid = true;
          for (const Measurement& m : ms) {
            const Pose<double> s = compose(q, m.motion);
            if (w.locate({s.x, s.y}) != Location::Inside) valid = false;
            const double eps = c.tolerance + 1e-12;
            if (std::abs(shooter.h(s.x, s.y, s.theta) - m.distance) > eps) ++bad;
          }
          if (!valid || bad > c.max_outliers || c.motion_tol_xy > 0) continue;
          ++consistent_checked;
          const int i = grid.cell_x(q.x), j = grid.cell_y(q.y), k = grid.cell_theta(q.theta);
          ASSERT_TRUE(pruned.contains(i, j, k)) << w.name() << " / " << c.name << " n=" << n;
          ASSERT_TRUE(polished.contains(i, j, k)) << w.name() << " / " << c.name << " n=" << n;
          ASSERT_TRUE(dense.contains(i, j, k)) << w.name() << " / " << c.name << " n=" << n;
        }
      }
    }
  }
  EXPECT_GE(comparisons, test::reduced() ? 6 : 40);
  EXPECT_GT(consistent_checked, test::reduced() ? 10 : 200);
  std::printf("%ld comparisons, %ld consistent poses checked\n", comparisons, consistent_checked);
}

// The lab, the floor plan and a generated 24-gon with 3 holes (from `seed`).
std::vector<Workspace> lab_floor_plan_and_holes(std::uint64_t seed) {
  std::vector<Workspace> ws;
  for (const char* f : {"lab_lidar.poly", "checkpoint.poly"}) ws.push_back(read_poly(test::map_path(f)));
  SceneOptions holes;
  holes.vertices = 24;
  holes.holes = 3;
  ws.push_back(generate_scene(seed, holes));
  return ws;
}

// Polish keeps a voxel exactly when its depth-first search finds a sub-voxel that the classifier
// keeps on the finer grid. Without edge pruning that classification is the dense one of
// subdivision = P (Theorem A), so polish must keep every plain voxel that subdivision keeps;
// it may keep more, since it reads the coarser grid's masks.
TEST(Refine, PolishKeepsEveryVoxelWithASurvivingSubVoxel) {
  const std::vector<Workspace> ws = lab_floor_plan_and_holes(22);
  std::size_t plain_voxels = 0, polished_voxels = 0;
  const std::vector<Case> cs = cases();
  for (std::size_t si = 0; si < ws.size(); ++si) {
    const Workspace& w = ws[si];
    const Localizer L(w);
    const RayShooter shooter(w);
    Rng rng(100);
    for (std::size_t ci = 0; ci < cs.size(); ++ci) {
      if (!in_reduced_run(si, ci)) continue;
      const Case& c = cs[ci];
      for (const int P : test::reduced() ? std::vector<int>{2} : std::vector<int>{2, 4}) {
        const Point2 at = test::random_point_in(w, rng);
        const Pose<double> q{at.x, at.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
        std::vector<Measurement> ms;
        for (const Motion<double>& g : c.motions) {
          const Pose<double> s = compose(q, g);
          if (w.locate({s.x, s.y}) != Location::Inside) continue;
          Measurement m;
          m.motion = g;
          m.distance = shooter.h(s.x, s.y, s.theta) + rng.uniform(-c.tolerance, c.tolerance);
          if (m.distance > 0) ms.push_back(m);
        }
        if (ms.empty()) continue;
        LocalizeOptions o;
        o.resolution = test::resolution(24, 12);
        o.tolerance = c.tolerance;
        o.max_outliers = c.max_outliers;
        o.motion_tolerance_xy = c.motion_tol_xy;
        o.motion_tolerance_theta = c.motion_tol_theta;
        o.prune_edges = false;
        o.polish = 1;
        const VoxelCloud plain = L.localize(ms, o).cloud;
        o.subdivision = P;
        const VoxelCloud subdivided = L.localize(ms, o).cloud;
        o.subdivision = 1;
        o.polish = P;
        o.polish_max_voxels = SIZE_MAX;
        const VoxelCloud polished = L.localize(ms, o).cloud;
        ASSERT_TRUE(subset(polished, plain)) << w.name() << " / " << c.name << " P=" << P;
        for (const std::uint64_t key : plain.keys()) {
          const VoxelIndex v = VoxelCloud::index_of(key);
          if (subdivided.contains(v.i, v.j, v.k))
            ASSERT_TRUE(polished.contains(v.i, v.j, v.k)) << w.name() << " / " << c.name << " P=" << P;
        }
        plain_voxels += plain.size();
        polished_voxels += polished.size();
      }
    }
  }
  std::printf("%zu plain voxels, %zu after polish\n", plain_voxels, polished_voxels);
  EXPECT_LT(polished_voxels, plain_voxels);  // polish removed something, so the test has teeth
}

// The cap on one search's classifications only ever keeps voxels: a larger cap keeps a subset of
// what a smaller one keeps, cap 0 keeps the plain cloud, and the truth stays at every cap.
TEST(Refine, PolishCapOnlyKeepsMoreVoxels) {
  const std::vector<Workspace> ws = lab_floor_plan_and_holes(23);
  const std::vector<long> caps = test::reduced() ? std::vector<long>{0, 16, 1024} : std::vector<long>{0, 9, 16, 64, 256, 4096};
  const std::size_t small_cap = std::find(caps.begin(), caps.end(), 16) - caps.begin();
  std::vector<std::size_t> total(caps.size(), 0);
  int trials = 0;
  for (const Workspace& w : ws) {
    const Localizer L(w);
    const RayShooter shooter(w);
    Rng rng(101);
    for (int t = 0; t < test::scaled(8, 2); ++t) {
      const Point2 at = test::random_point_in(w, rng);
      const Pose<double> q{at.x, at.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
      const std::vector<Measurement> ms = test::readings(shooter, q, test::rotations(3 + t % 3));
      LocalizeOptions o;
      o.resolution = test::resolution(40, 16);
      o.tolerance = 0.005;
      o.polish = 1;
      const VoxelCloud plain = L.localize(ms, o).cloud;
      o.polish = 4;
      o.polish_max_voxels = SIZE_MAX;
      const Grid g(w.bbox(), o.resolution);
      VoxelCloud larger_cap = plain;
      for (std::size_t c = 0; c < caps.size(); ++c) {
        o.polish_max_boxes = caps[c];
        const VoxelCloud cloud = L.localize(ms, o).cloud;
        if (c == 0) ASSERT_EQ(cloud.keys(), plain.keys()) << w.name() << " trial " << t;
        ASSERT_TRUE(subset(cloud, larger_cap)) << w.name() << " trial " << t << " cap " << caps[c];
        ASSERT_TRUE(cloud.contains(g.cell_x(q.x), g.cell_y(q.y), g.cell_theta(q.theta))) << w.name() << " cap " << caps[c];
        total[c] += cloud.size();
        larger_cap = cloud;
      }
      ++trials;
    }
  }
  for (std::size_t c = 0; c < caps.size(); ++c) std::printf("cap %ld: %zu voxels\n", caps[c], total[c]);
  // The caps bind: a small cap leaves voxels that the full search removes.
  EXPECT_GT(total[0], total[small_cap]);
  EXPECT_GT(total[small_cap], total.back());
  EXPECT_GE(trials, 6);
}

// A mask is conservative (every cell holding a point of W is marked), and a mask over a window
// answers as the whole mask does for ranges inside the window and "marked" for any other.
TEST(CellMask, MarksEveryCellOfWAndAWindowAnswersAsTheWholeMask) {
  Rng rng(31);
  std::size_t inside = 0, outside = 0;
  for (const Workspace& w : test::test_scenes()) {
    for (const int n : {1, 37, 64}) {
      const Grid g(w.bbox(), n);
      const CellMask whole(w, g);
      for (int t = 0; t < 200; ++t) {
        const Point2 p = test::random_point_in(w, rng);
        ASSERT_TRUE(whole.cell(g.cell_x(p.x), g.cell_y(p.y))) << w.name() << " n=" << n;
      }
      for (const Edge& e : w.edges()) ASSERT_TRUE(whole.cell(g.cell_x(e.a.x), g.cell_y(e.a.y))) << w.name();
      const auto [whole_outer, whole_band] = CellMask::outer_and_band(w, w, g, CellMask::all(g));
      for (int t = 0; t < 20; ++t) {
        auto pick = [&](int lo, int hi) { return lo + static_cast<int>(rng.uniform() * (hi - lo + 1)); };
        const int i0 = pick(-2, n), j0 = pick(-2, n);
        const CellWindow win{i0, pick(i0, n + 2), j0, pick(j0, n + 2)};
        const CellMask part(w, g, win);
        const auto [part_outer, part_band] = CellMask::outer_and_band(w, w, g, win);
        for (int r = 0; r < 200; ++r) {
          const int a0 = pick(-1, n), b0 = pick(-1, n), a1 = pick(a0 - 1, n), b1 = pick(b0 - 1, n);
          const int c0 = std::max(a0, 0), c1 = std::min(a1, n - 1), d0 = std::max(b0, 0), d1 = std::min(b1, n - 1);
          const bool empty = c0 > c1 || d0 > d1;
          const bool within = c0 >= win.i0 && c1 < win.i1 && d0 >= win.j0 && d1 < win.j1;
          (within || empty ? inside : outside) += 1;
          const bool expect = !empty && (!within || whole.any(a0, a1, b0, b1));
          ASSERT_EQ(part.any(a0, a1, b0, b1), expect) << w.name() << " n=" << n;
          ASSERT_EQ(part_outer.any(a0, a1, b0, b1), expect) << w.name() << " n=" << n;
          ASSERT_EQ(part_band.any(a0, a1, b0, b1), !empty && (!within || whole_band.any(a0, a1, b0, b1)));
        }
      }
    }
  }
  EXPECT_GT(inside, 1000u);
  EXPECT_GT(outside, 1000u);
}

// A mask marks a cell whose centre lies inside W and leaves one whose centre lies outside, farther
// from ∂W than the cell's diagonal; a raster's mask marks exactly the cells that meet an on
// pixel, up to its margin. Over scenes with holes, a grid's map and cells of several sizes.
TEST(CellMask, AgreesWithTheGeometryAwayFromTheBoundary) {
  std::vector<Workspace> scenes = test::test_scenes();
  const MapInterval grid = load_map_interval(test::map_path("ros/tb3_sandbox.yaml"));
  scenes.push_back(grid.inner());
  Rng rng(32);
  long marked = 0, left = 0;
  for (const Workspace& w : scenes)
    for (const int n : {37, 64, 300}) {
      const Grid g(w.bbox(), n);
      const CellMask mask(w, g);
      const double diagonal = std::hypot(w.bbox().width() / n, w.bbox().height() / n);
      for (int t = 0; t < 2000; ++t) {
        const int i = static_cast<int>(rng.next() % n), j = static_cast<int>(rng.next() % n);
        const Point2 c{0.5 * (g.x_lo(i) + g.x_hi(i + 1)), 0.5 * (g.y_lo(j) + g.y_hi(j + 1))};
        double d = std::numeric_limits<double>::infinity();
        for (const Edge& e : w.edges()) d = std::min(d, distance_to_segment(c, e.a, e.b));
        if (d <= 1.01 * diagonal) continue;
        const bool in = w.locate(c) == Location::Inside;
        ASSERT_EQ(mask.cell(i, j), in) << w.name() << " n=" << n << " cell " << i << ", " << j;
        ++(in ? marked : left);
      }
    }
  EXPECT_GT(marked, 10000);
  EXPECT_GT(left, 3000);
  const PixelRaster& r = *grid.positions();
  for (const int n : {50, 128, 333}) {
    const Grid g(grid.outer().bbox(), n);
    const CellMask mask(r, g, CellMask::all(g));
    const double margin = 0.01 * std::min(g.box().width(), g.box().height()) / n;
    for (int t = 0; t < 3000; ++t) {
      const int i = static_cast<int>(rng.next() % n), j = static_cast<int>(rng.next() % n);
      // The on pixels meeting the cell grown by the margin, and those meeting it shrunk by it.
      bool meets_grown = false, meets_shrunk = false;
      const int p0 = static_cast<int>(std::floor((g.x_lo(i) - r.origin_x) / r.resolution)) - 1;
      const int p1 = static_cast<int>(std::floor((g.x_hi(i + 1) - r.origin_x) / r.resolution)) + 1;
      const int q0 = static_cast<int>(std::floor((g.y_lo(j) - r.origin_y) / r.resolution)) - 1;
      const int q1 = static_cast<int>(std::floor((g.y_hi(j + 1) - r.origin_y) / r.resolution)) + 1;
      for (int q = q0; q <= q1; ++q)
        for (int p = p0; p <= p1; ++p) {
          if (!r.at(p, q)) continue;
          const double x0 = r.origin_x + p * r.resolution, y0 = r.origin_y + q * r.resolution;
          auto overlaps = [&](double grow) {
            return x0 <= g.x_hi(i + 1) + grow && x0 + r.resolution >= g.x_lo(i) - grow &&
                   y0 <= g.y_hi(j + 1) + grow && y0 + r.resolution >= g.y_lo(j) - grow;
          };
          meets_grown = meets_grown || overlaps(margin);
          meets_shrunk = meets_shrunk || overlaps(-margin);
        }
      if (meets_shrunk) ASSERT_TRUE(mask.cell(i, j)) << "n=" << n << " cell " << i << ", " << j;
      if (!meets_grown) ASSERT_FALSE(mask.cell(i, j)) << "n=" << n << " cell " << i << ", " << j;
    }
  }
}

// A one-shot query polishes with masks over the cells its small components' sensors may reach; a
// Localizer that already holds the whole grid's masks uses those. The window loses nothing: both
// give the same cloud, long moves included.
TEST(Refine, PolishOverAWindowKeepsWhatTheWholeMasksKeep) {
  const std::vector<Workspace> ws = lab_floor_plan_and_holes(24);
  Rng rng(7);
  std::size_t voxels = 0, queries = 0;
  const int trials = test::scaled(9, 4);
  for (const Workspace& w : ws) {
    const RayShooter shooter(w);
    const double span = std::max(w.bbox().width(), w.bbox().height());
    LocalizeOptions o;
    o.resolution = test::resolution(64, 32);
    o.tolerance = 0.01 * span;
    const Localizer warm(w);
    {
      // One reading: its cloud covers the map, so polish builds and keeps the whole grid's masks.
      LocalizeOptions all = o;
      all.polish_max_voxels = SIZE_MAX;
      all.polish_max_boxes = 0;
      Measurement m;
      m.distance = 0.2 * span;
      warm.localize({m}, all);
    }
    for (int t = 0; t < trials; ++t) {
      const Point2 at = test::random_point_in(w, rng);
      const Pose<double> q{at.x, at.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
      const double step = (t % 3 == 0 ? 0.3 : 0.03) * span;
      std::vector<Motion<double>> gs{{0, 0, 0}};
      for (int i = 1; i < 4; ++i) gs.push_back({rng.uniform(-step, step), rng.uniform(-step, step), i * 1.3});
      std::vector<Measurement> ms;
      for (const Motion<double>& g : gs) {
        const Pose<double> s = compose(q, g);
        if (w.locate({s.x, s.y}) != Location::Inside) continue;
        Measurement m;
        m.motion = g;
        m.distance = shooter.h(s.x, s.y, s.theta);
        ms.push_back(m);
      }
      if (ms.size() < 2) continue;
      const Localizer fresh(w);
      const Result a = fresh.localize(ms, o), b = warm.localize(ms, o);
      ASSERT_EQ(a.cloud.keys(), b.cloud.keys()) << w.name() << " query " << t;
      voxels += a.cloud.size();
      ++queries;
    }
  }
  EXPECT_GE(queries, static_cast<std::size_t>(trials));  // of 3 · trials
  EXPECT_GT(voxels, 0u);
}

// A box of positions narrowed to a raster's pixels (proofs/04 Theorem C, step 1) keeps every
// point of every pixel inside the box, and reaches no more than a hair beyond them: random rasters
// near and far from the origin, random boxes, the clipped pixels' corners checked.
TEST(Refine, RasterHullKeepsEveryPixelPointOfTheBox) {
  Rng rng(41);
  long boxes = 0, narrowed = 0, empty = 0;
  for (int t = 0; t < test::scaled(400, 40); ++t) {
    PixelRaster r;
    r.width = 1 + static_cast<int>(rng.next() % 40);
    r.height = 1 + static_cast<int>(rng.next() % 40);
    r.resolution = std::array{0.05, 0.1, 0.025, 1.0 / 3}[rng.next() % 4];
    const double far = rng.uniform() < 0.3 ? 1e4 : 1;
    r.origin_x = rng.uniform(-5, 5) * far;
    r.origin_y = rng.uniform(-5, 5) * far;
    const double density = rng.uniform(0.02, 0.6);
    r.on.resize(static_cast<std::size_t>(r.width) * r.height);
    for (auto& v : r.on) v = rng.uniform() < density;
    const double res = r.resolution;
    for (int b = 0; b < 20; ++b) {
      const double x0 = r.origin_x + rng.uniform(-2, r.width + 2) * res, x1 = x0 + rng.uniform(0, 10) * res;
      const double y0 = r.origin_y + rng.uniform(-2, r.height + 2) * res, y1 = y0 + rng.uniform(0, 10) * res;
      RoundingGuard guard;
      Interval hx(x0, x1), hy(y0, y1);
      const bool any = detail::raster_hull(r, hx, hy);
      ++boxes;
      double cx0 = INFINITY, cx1 = -INFINITY, cy0 = INFINITY, cy1 = -INFINITY;  // hull of the clipped pixels
      for (int j = 0; j < r.height; ++j)
        for (int i = 0; i < r.width; ++i) {
          if (!r.at(i, j)) continue;
          const double a0 = std::max(x0, r.origin_x + i * res), a1 = std::min(x1, r.origin_x + (i + 1) * res);
          const double b0 = std::max(y0, r.origin_y + j * res), b1 = std::min(y1, r.origin_y + (j + 1) * res);
          if (a0 > a1 || b0 > b1) continue;
          cx0 = std::min(cx0, a0), cx1 = std::max(cx1, a1), cy0 = std::min(cy0, b0), cy1 = std::max(cy1, b1);
        }
      if (cx0 > cx1) {
        empty += !any;
        continue;
      }
      ASSERT_TRUE(any) << "a pixel meets the box";
      ASSERT_GE(hx.inf(), x0);
      ASSERT_LE(hx.sup(), x1);
      ASSERT_GE(hy.inf(), y0);
      ASSERT_LE(hy.sup(), y1);
      ASSERT_LE(hx.inf(), cx0);
      ASSERT_GE(hx.sup(), cx1);
      ASSERT_LE(hy.inf(), cy0);
      ASSERT_GE(hy.sup(), cy1);
      const double hair = 1e-6 * res + 1e-11 * far;
      EXPECT_GE(hx.inf(), cx0 - hair);
      EXPECT_LE(hx.sup(), cx1 + hair);
      EXPECT_GE(hy.inf(), cy0 - hair);
      EXPECT_LE(hy.sup(), cy1 + hair);
      narrowed += hx.sup() - hx.inf() < x1 - x0 - 1e-3 * res || hy.sup() - hy.inf() < y1 - y0 - 1e-3 * res;
    }
  }
  std::printf("%ld boxes: %ld narrowed, %ld left empty\n", boxes, narrowed, empty);
  EXPECT_GT(narrowed, boxes / 4);
  EXPECT_GT(empty, 0);
}

TEST(Refine, OutputIsDeterministicAcrossRuns) {
  const Localizer L(read_poly(test::map_path("checkpoint.poly")));
  std::vector<Measurement> ms;
  const double d[] = {3.1, 2.2, 5.0, 1.7};
  for (int i = 0; i < 4; ++i) {
    Measurement m;
    m.motion = {0, 0, i * std::numbers::pi / 4};
    m.distance = d[i];
    ms.push_back(m);
  }
  LocalizeOptions o;
  o.resolution = 128;
  o.tolerance = 0.05;
  const Result a = L.localize(ms, o);
  for (int r = 0; r < 3; ++r) EXPECT_EQ(L.localize(ms, o).cloud.keys(), a.cloud.keys());
  // With an outlier allowed, boxes carry excluded readings whose lists are stale (reused list
  // sets): the answer must not depend on which thread ran which box before, nor on the count.
  o.max_outliers = 1;
  const std::vector<std::uint64_t> first = L.localize(ms, o).cloud.keys();
  EXPECT_FALSE(first.empty());
  for (const int threads : {1, 2, 4, 2, 4}) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
    EXPECT_EQ(L.localize(ms, o).cloud.keys(), first) << threads << " threads";
  }
}

}  // namespace
}  // namespace fdml
