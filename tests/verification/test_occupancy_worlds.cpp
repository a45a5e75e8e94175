// Occupancy grids under map_server's meaning (proofs/04 C6): worlds whose wall faces lie inside
// the occupied pixels that border free space keep the truth in the certified cloud. A world is
// the free pixels grown by t ∈ {0, ¼, ½, ¾} pixel into their occupied neighbours, on a 4×
// lattice; its readings come from a ray caster that walks that lattice here, independent of
// fdml's polygons.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <initializer_list>
#include <numbers>
#include <queue>

#include "fdml/cspace/grid.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/io/map.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

constexpr int kSub = 4;  // sub-pixels per pixel and axis
using Real = long double;

struct World {
  const OccupancyGrid* g;
  int w = 0, h = 0;                // sub-pixels, row 0 at the bottom
  std::vector<std::uint8_t> free;  // the robot's connected free space
  bool at(int i, int j) const { return i >= 0 && j >= 0 && i < w && j < h && free[std::size_t(j) * w + i]; }
  // Image pixel of sub-pixel (i, j).
  Occupancy pixel(int i, int j) const { return g->at(i / kSub, g->height - 1 - j / kSub); }
};

// The world's free space: the sub-pixels of `on` 4-connected to sub-pixel `seed` (none when the
// seed is off).
void keep_seed_component(World& wd, const std::vector<std::uint8_t>& on, std::pair<int, int> seed) {
  wd.free.assign(on.size(), 0);
  if (!on[std::size_t(seed.second) * wd.w + seed.first]) return;
  std::queue<std::pair<int, int>> fill;
  fill.push(seed);
  wd.free[std::size_t(seed.second) * wd.w + seed.first] = 1;
  while (!fill.empty()) {
    const auto [i, j] = fill.front();
    fill.pop();
    for (const auto [di, dj] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
      const int a = i + di, b = j + dj;
      if (a < 0 || b < 0 || a >= wd.w || b >= wd.h) continue;
      const std::size_t k = std::size_t(b) * wd.w + a;
      if (on[k] && !wd.free[k]) {
        wd.free[k] = 1;
        fill.push({a, b});
      }
    }
  }
}

// Free pixels grown by `steps` sub-pixels (L∞) into occupied pixels (and unknown ones when
// `into_unknown`: C6′ lets a face lie there too); unknown pixels are obstacles. With `keep_whole`,
// an occupied pixel that growth would clear keeps its whole obstacle (C7's worlds). Keeps the
// 4-connected part holding sub-pixel `seed`.
World make_world(const OccupancyGrid& g, int steps, std::pair<int, int> seed, bool into_unknown, bool keep_whole) {
  World wd{&g, g.width * kSub, g.height * kSub, {}};
  std::vector<std::uint8_t> on(std::size_t(wd.w) * wd.h, 0);
  std::vector<int> dist(on.size(), 1 << 20);
  std::queue<std::pair<int, int>> q;
  for (int j = 0; j < wd.h; ++j)
    for (int i = 0; i < wd.w; ++i)
      if (wd.pixel(i, j) == Occupancy::Free) {
        on[std::size_t(j) * wd.w + i] = 1;
        dist[std::size_t(j) * wd.w + i] = 0;
        q.push({i, j});
      }
  while (!q.empty()) {
    const auto [i, j] = q.front();
    q.pop();
    const int d = dist[std::size_t(j) * wd.w + i];
    if (d == steps) continue;
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di) {
        const int a = i + di, b = j + dj;
        if (a < 0 || b < 0 || a >= wd.w || b >= wd.h || wd.pixel(a, b) == Occupancy::Free) continue;
        if (wd.pixel(a, b) == Occupancy::Unknown && !into_unknown) continue;
        const std::size_t k = std::size_t(b) * wd.w + a;
        if (dist[k] <= d + 1) continue;
        dist[k] = d + 1;
        on[k] = 1;
        q.push({a, b});
      }
  }
  if (keep_whole)
    for (int pj = 0; pj < g.height; ++pj)
      for (int pi = 0; pi < g.width; ++pi) {
        if (g.at(pi, g.height - 1 - pj) == Occupancy::Free) continue;
        bool cleared = true;
        for (int b = 0; b < kSub; ++b)
          for (int a = 0; a < kSub; ++a) cleared = cleared && on[std::size_t(pj * kSub + b) * wd.w + pi * kSub + a];
        if (cleared)
          for (int b = 0; b < kSub; ++b)
            for (int a = 0; a < kSub; ++a) on[std::size_t(pj * kSub + b) * wd.w + pi * kSub + a] = 0;
      }
  keep_seed_component(wd, on, seed);
  return wd;
}

// Distance from (x, y), in sub-pixel units, along (dx, dy) (unit) to the first sub-pixel outside
// the world: a walk through the lattice cell by cell.
Real cast(const World& wd, Real x, Real y, Real dx, Real dy) {
  int i = static_cast<int>(std::floor(x)), j = static_cast<int>(std::floor(y));
  const int si = dx > 0 ? 1 : -1, sj = dy > 0 ? 1 : -1;
  const Real tdx = dx != 0 ? 1 / std::abs(dx) : INFINITY, tdy = dy != 0 ? 1 / std::abs(dy) : INFINITY;
  Real tx = dx != 0 ? ((dx > 0 ? i + 1 - x : x - i) * tdx) : INFINITY;
  Real ty = dy != 0 ? ((dy > 0 ? j + 1 - y : y - j) * tdy) : INFINITY;
  for (;;) {
    Real t;
    if (tx < ty) {
      t = tx;
      tx += tdx;
      i += si;
    } else {
      t = ty;
      ty += tdy;
      j += sj;
    }
    if (!wd.at(i, j)) return t;
  }
}

// Six readings π/4 apart from sub-pixel point (u, v) at heading theta, exact, in metres.
std::vector<Measurement> turn_readings(const World& wd, Real u, Real v, Real theta) {
  std::vector<Measurement> ms;
  for (int i = 0; i < 6; ++i) {
    Measurement r;
    r.motion = {0, 0, wrap_angle(i * std::numbers::pi / 4)};
    const Real a = theta + r.motion.dtheta;
    r.distance = static_cast<double>(cast(wd, u, v, std::cos(a), std::sin(a)) * wd.g->resolution / kSub);
    ms.push_back(r);
  }
  return ms;
}

// Sub-pixel point (u, v) of the grid's world in map coordinates (the image turned by the origin's
// yaw about the origin, as map_server places it).
Point2 map_point(const OccupancyGrid& g, Real u, Real v) {
  const Real x = u * g.resolution / kSub, y = v * g.resolution / kSub;
  const Real c = std::cos(Real(g.origin_yaw)), s = std::sin(Real(g.origin_yaw));
  return {static_cast<double>(g.origin_x + c * x - s * y), static_cast<double>(g.origin_y + s * x + c * y)};
}

// The sub-pixel of the grid's world that holds map point p.
std::pair<int, int> sub_pixel_of(const OccupancyGrid& g, Point2 p) {
  const Real x = Real(p.x) - g.origin_x, y = Real(p.y) - g.origin_y;
  const Real c = std::cos(Real(g.origin_yaw)), s = std::sin(Real(g.origin_yaw));
  return {static_cast<int>(std::floor((c * x + s * y) / g.resolution * kSub)),
          static_cast<int>(std::floor((-s * x + c * y) / g.resolution * kSub))};
}

OccupancyOptions reading_unknown_as(UnknownPixels u) {
  OccupancyOptions o;
  o.unknown = u;
  return o;
}

OccupancyOptions reading(UnknownPixels u, ThinWalls t) {
  OccupancyOptions o = reading_unknown_as(u);
  o.thin_walls = t;
  return o;
}

struct MapCase {
  OccupancyGrid grid;
  OccupancyOptions options;
  UnknownPixels unknown;
  ThinWalls thin;
  Localizer localizer;
  explicit MapCase(OccupancyGrid g, UnknownPixels u = UnknownPixels::MayBeFree, ThinWalls t = ThinWalls::MayHaveGaps)
      : MapCase(std::move(g), reading(u, t)) {}
  MapCase(OccupancyGrid g, const OccupancyOptions& o)
      : grid(std::move(g)), options(o), unknown(o.unknown), thin(o.thin_walls), localizer(occupancy_to_map(grid, o)) {}
};

// C8's oracle, on the world's lattice: the sub-pixels every point of which lies at least
// `clearance` metres from every sub-pixel outside the world (closed squares; beyond the lattice is
// outside), reached from sub-pixel `seed` through such sub-pixels that share an edge.
std::vector<std::uint8_t> reach_at_clearance(const World& wd, double clearance, std::pair<int, int> seed) {
  const double c = clearance / wd.g->resolution * kSub, c2 = c * c;
  const int r = static_cast<int>(std::ceil(c)) + 1;
  std::vector<std::uint8_t> clear(wd.free.size(), 1);
  for (int nj = -1; nj <= wd.h; ++nj)
    for (int ni = -1; ni <= wd.w; ++ni) {
      if (wd.at(ni, nj)) continue;
      bool borders = false;  // the nearest outside square to a world square touches the world
      for (int b = -1; b <= 1; ++b)
        for (int a = -1; a <= 1; ++a) borders = borders || wd.at(ni + a, nj + b);
      if (!borders) continue;
      for (int dj = -r; dj <= r; ++dj)
        for (int di = -r; di <= r; ++di) {
          const int i = ni + di, j = nj + dj;
          if (i < 0 || j < 0 || i >= wd.w || j >= wd.h) continue;
          const double gx = std::max(std::abs(di) - 1, 0), gy = std::max(std::abs(dj) - 1, 0);
          if (gx * gx + gy * gy < c2) clear[std::size_t(j) * wd.w + i] = 0;
        }
    }
  std::vector<std::uint8_t> reached(wd.free.size(), 0);
  const std::size_t s = std::size_t(seed.second) * wd.w + seed.first;
  if (!wd.free[s] || !clear[s]) return reached;
  std::queue<std::pair<int, int>> q;
  q.push(seed);
  reached[s] = 1;
  while (!q.empty()) {
    const auto [i, j] = q.front();
    q.pop();
    for (const auto [di, dj] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
      const int a = i + di, b = j + dj;
      if (!wd.at(a, b)) continue;
      const std::size_t k = std::size_t(b) * wd.w + a;
      if (clear[k] && !reached[k]) {
        reached[k] = 1;
        q.push({a, b});
      }
    }
  }
  return reached;
}

// Whether the world meets C7's (M4): in every run of occupied pixels (rows and columns), the
// obstacle (what is not the robot's free space, as the ray caster sees it) inside the run joins
// its first pixel to its last, through sub-pixels that touch (8-neighbours, closed squares).
bool meets_solid_runs(const World& wd) {
  const OccupancyGrid& g = *wd.g;
  auto occupied = [&](int i, int j) {
    return i >= 0 && j >= 0 && i < g.width && j < g.height && g.at(i, g.height - 1 - j) == Occupancy::Occupied;
  };
  std::vector<std::uint8_t> seen;
  for (const bool rows : {true, false}) {
    const int nu = rows ? g.width : g.height, nv = rows ? g.height : g.width;
    for (int v = 0; v < nv; ++v)
      for (int u = 0; u < nu;) {
        auto occ = [&](int a) { return rows ? occupied(a, v) : occupied(v, a); };
        if (!occ(u)) {
          ++u;
          continue;
        }
        int end = u;
        while (end < nu && occ(end)) ++end;
        // Sub-pixel box of the run: [i0, i1) × [j0, j1).
        const int i0 = (rows ? u : v) * kSub, i1 = (rows ? end : v + 1) * kSub;
        const int j0 = (rows ? v : u) * kSub, j1 = (rows ? v + 1 : end) * kSub;
        auto in_first = [&](int i, int j) { return rows ? i < (u + 1) * kSub : j < (u + 1) * kSub; };
        auto in_last = [&](int i, int j) { return rows ? i >= (end - 1) * kSub : j >= (end - 1) * kSub; };
        seen.assign(std::size_t(i1 - i0) * (j1 - j0), 0);
        auto mark = [&](int i, int j) {
          std::uint8_t& m = seen[std::size_t(j - j0) * (i1 - i0) + (i - i0)];
          const bool fresh = !m;
          m = 1;
          return fresh;
        };
        std::queue<std::pair<int, int>> q;
        for (int j = j0; j < j1; ++j)
          for (int i = i0; i < i1; ++i)
            if (in_first(i, j) && !wd.at(i, j) && mark(i, j)) q.push({i, j});
        bool joined = false;
        while (!q.empty() && !joined) {
          const auto [i, j] = q.front();
          q.pop();
          joined = in_last(i, j);
          for (int dj = -1; dj <= 1; ++dj)
            for (int di = -1; di <= 1; ++di) {
              const int a = i + di, b = j + dj;
              if (a < i0 || b < j0 || a >= i1 || b >= j1 || wd.at(a, b) || !mark(a, b)) continue;
              q.push({a, b});
            }
        }
        if (!joined) return false;
        u = end;
      }
  }
  return true;
}

// A 20 × 20 px room at 5 cm whose walls (one pixel thick) hold a pillar of 2 × 2 px.
OccupancyGrid mid_pixel_room() {
  OccupancyGrid g;
  g.width = g.height = 20;
  g.resolution = 0.05;
  g.origin_x = 3.0;
  g.origin_y = -1.0;
  g.name = "room20";
  g.cells.assign(400, Occupancy::Free);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 20; ++c)
      if (r == 0 || c == 0 || r == 19 || c == 19 || (r >= 12 && r < 14 && c >= 5 && c < 7))
        g.cells[r * 20 + c] = Occupancy::Occupied;
  return g;
}

// `in_front_of_faces`: the robot stands only in the grown part of occupied pixels, in front of a
// wall face (the positions whose lower bound C5 step 2b decides).
void run(const MapCase& m, int trials, int n, Rng& rng, int& in_cloud, int& total, int& skipped,
         bool in_front_of_faces = false) {
  const OccupancyGrid& g = m.grid;
  ASSERT_EQ(g.origin_yaw, 0);
  const MapInterval& map = m.localizer.map();
  const Grid grid(map.outer().bbox(), n);
  for (int t = 0; t < trials; ++t) {
    // t = steps / 4 pixel; in front of faces, at least a quarter pixel.
    const int steps = in_front_of_faces ? 1 + static_cast<int>(rng.next() % (kSub - 1)) : static_cast<int>(rng.next() % kSub);
    // A free pixel of W⁻ for the robot's region (with a clearance, the map's seed: C8 keeps the
    // positions reachable from it), then a random position of its world.
    const double clearance = m.options.clearance;
    const Point2 p = clearance > 0 ? *m.options.seed : test::random_point_in(map.inner(), rng);
    const int si = static_cast<int>((p.x - g.origin_x) / g.resolution * kSub);
    const int sj = static_cast<int>((p.y - g.origin_y) / g.resolution * kSub);
    if (g.at(si / kSub, g.height - 1 - sj / kSub) != Occupancy::Free) {
      ++skipped;
      continue;
    }
    const bool closed = m.unknown == UnknownPixels::Obstacle;
    const bool solid = m.thin == ThinWalls::Solid;
    // C7 and C8 assume that each occupied pixel keeps a point of its obstacle: no pixel cleared whole.
    const World wd = make_world(g, steps, {si, sj}, closed, solid || clearance > 0);
    // Growth keeps every world pixel within a pixel of one not occupied: C6's (M2) holds; C7's
    // (M4) need not.
    if (solid && !meets_solid_runs(wd)) {
      ++skipped;
      continue;
    }
    // The robot stands in the free pixels or in front of a wall face: a random sub-pixel of the
    // world that is not in an unknown pixel (C6′: unknown pixels hold faces, so it may).
    // With a clearance, only where the robot keeps it and can reach at it (the oracle).
    const std::vector<std::uint8_t> reached = clearance > 0 ? reach_at_clearance(wd, clearance, {si, sj}) : wd.free;
    std::vector<std::size_t> cells;
    for (std::size_t k = 0; k < wd.free.size(); ++k) {
      const Occupancy c = wd.pixel(int(k % wd.w), int(k / wd.w));
      if (wd.free[k] && reached[k] && (closed || c != Occupancy::Unknown) && (!in_front_of_faces || c != Occupancy::Free))
        cells.push_back(k);
    }
    if (cells.empty()) {
      ++skipped;
      continue;
    }
    const std::size_t k = cells[rng.next() % cells.size()];
    const Real u = Real(k % wd.w) + rng.uniform(0.01, 0.99), v = Real(k / wd.w) + rng.uniform(0.01, 0.99);
    const Real theta = rng.uniform(-std::numbers::pi, std::numbers::pi);
    const double sigma = 0.01;
    std::vector<Measurement> ms = turn_readings(wd, u, v, theta);
    // Clamped at 0, as a sensor reports: still within σ of h.
    for (Measurement& r : ms) r.distance = std::max(0.0, r.distance + 0.9 * rng.uniform(-sigma, sigma));
    LocalizeOptions o;
    o.resolution = n;
    o.tolerance = sigma;
    const Result r = m.localizer.localize(ms, o);
    ASSERT_NE(r.status, Status::BudgetExceeded) << g.name;
    const Point2 at = map_point(g, u, v);
    const bool inside = r.cloud.contains(grid.cell_x(at.x), grid.cell_y(at.y), grid.cell_theta(double(theta)));
    EXPECT_TRUE(inside) << g.name << " t=" << steps << "/4 pose " << at.x << " " << at.y << " " << double(theta);
    in_cloud += inside;
    ++total;
  }
}

struct Tally {
  int in_cloud = 0, total = 0, skipped = 0;
};

// `anywhere` trials with the robot anywhere in its world, then `in_front` in front of wall faces.
void run_both(const MapCase& m, int anywhere, int in_front, int n, Rng& rng, Tally& t) {
  run(m, anywhere, n, rng, t.in_cloud, t.total, t.skipped);
  run(m, in_front, n, rng, t.in_cloud, t.total, t.skipped, true);
}

void expect_truth_always(const Tally& t, int at_least) {
  std::printf("%d of %d trials with the truth in the cloud (%d skipped)\n", t.in_cloud, t.total, t.skipped);
  EXPECT_EQ(t.in_cloud, t.total);
  EXPECT_GE(t.total, at_least);
}

MapCase ros_map(const char* name, UnknownPixels u, ThinWalls t) {
  return MapCase(read_occupancy_yaml(test::map_path(std::string("ros/") + name + ".yaml")), u, t);
}

// run_both on each named map of data/maps/ros at n = 128, read as `u` and `t`.
void run_ros_maps(std::initializer_list<const char*> names, UnknownPixels u, ThinWalls t, int anywhere, int in_front,
                  Rng& rng, Tally& tally) {
  for (const char* name : names) {
    run_both(ros_map(name, u, t), anywhere, in_front, test::resolution(128, 32), rng, tally);
    if (::testing::Test::HasFatalFailure()) return;
  }
}

// A rough world of the grid, as (M2) allows it and uniform growth never makes it: every free pixel
// is free; each occupied pixel 8-adjacent to a pixel of R ∪ F (R: the 8-connected free and unknown
// pixels around the seed) holds its own face — solid, a random scatter of its sub-pixels, a slanted
// half-plane, or growth from one side —, the unknown pixels of R are free, blocked or scattered, and
// no seam is crossed (a pixel edge between two blocked pixels that no pixel of R ∪ F touches keeps
// the obstacle on both sides). With `unknown_blocked` (C6′) unknown pixels are read as occupied
// ones first. Keeps the 4-connected part holding sub-pixel `seed`.
// `stand` marks where (M3) lets the robot stand: the world's sub-pixels in a free pixel of R or in
// an occupied one that touches such a pixel.
struct RoughWorld {
  World world;
  std::vector<std::uint8_t> stand;
};

RoughWorld make_rough_world(const OccupancyGrid& g, Rng& rng, std::pair<int, int> seed, bool unknown_blocked) {
  RoughWorld rw{World{&g, g.width * kSub, g.height * kSub, {}}, {}};
  World& wd = rw.world;
  const int pw = g.width, ph = g.height;
  // Pixel (pi, pj), row 0 at the bottom; unknown read as occupied with `unknown_blocked`.
  auto cell = [&](int pi, int pj) {
    const Occupancy c = g.at(pi, ph - 1 - pj);
    return unknown_blocked && c == Occupancy::Unknown ? Occupancy::Occupied : c;
  };
  auto inside = [&](int pi, int pj) { return pi >= 0 && pj >= 0 && pi < pw && pj < ph; };
  std::vector<std::uint8_t> region(std::size_t(pw) * ph, 0);  // R
  {
    std::queue<std::pair<int, int>> q;
    const int s0 = seed.first / kSub, s1 = seed.second / kSub;
    region[std::size_t(s1) * pw + s0] = 1;
    q.push({s0, s1});
    while (!q.empty()) {
      const auto [i, j] = q.front();
      q.pop();
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          const int a = i + di, b = j + dj;
          if (!inside(a, b) || cell(a, b) == Occupancy::Occupied || region[std::size_t(b) * pw + a]) continue;
          region[std::size_t(b) * pw + a] = 1;
          q.push({a, b});
        }
    }
  }
  auto in_rf = [&](int pi, int pj) {
    return inside(pi, pj) && (region[std::size_t(pj) * pw + pi] || cell(pi, pj) == Occupancy::Free);
  };
  auto blocked = [&](int pi, int pj) { return inside(pi, pj) && !in_rf(pi, pj); };
  std::vector<std::uint8_t> on(std::size_t(wd.w) * wd.h, 0);
  // R's unknown pixels: all solid, all free, all scattered, or each pixel its own way.
  const int unknown_mode = static_cast<int>(rng.next() % 4);
  auto set = [&](int pi, int pj, int a, int b, bool v) { on[std::size_t(pj * kSub + b) * wd.w + pi * kSub + a] = v; };
  for (int pj = 0; pj < ph; ++pj)
    for (int pi = 0; pi < pw; ++pi) {
      const Occupancy c = cell(pi, pj);
      bool borders = false;
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) borders = borders || ((di || dj) && in_rf(pi + di, pj + dj));
      int mode = 0;  // 0 solid, 1 free, 2 scatter, 3 half-plane, 4 grown from a side
      if (c == Occupancy::Free)
        mode = 1;
      else if (c == Occupancy::Unknown && region[std::size_t(pj) * pw + pi])
        mode = unknown_mode < 3 ? unknown_mode : static_cast<int>(rng.next() % 3);
      else if (borders)
        mode = std::array{0, 2, 3, 3, 4}[rng.next() % 5];
      if (mode == 0) continue;
      const double density = rng.uniform(0.1, 0.95);
      const double phi = rng.uniform(-std::numbers::pi, std::numbers::pi), offset = rng.uniform(-2.5, 2.5);
      const int side = static_cast<int>(rng.next() % 4), depth = 1 + static_cast<int>(rng.next() % (kSub - 1));
      for (int b = 0; b < kSub; ++b)
        for (int a = 0; a < kSub; ++a) {
          const double cx = a + 0.5 - kSub / 2.0, cy = b + 0.5 - kSub / 2.0;
          const int from_side = std::array{a, kSub - 1 - a, b, kSub - 1 - b}[side];
          const bool v = mode == 1 || (mode == 2 && rng.uniform() < density) ||
                         (mode == 3 && std::cos(phi) * cx + std::sin(phi) * cy > offset) || (mode == 4 && from_side < depth);
          set(pi, pj, a, b, v);
        }
    }
  // Seams: between blocked pixels (pi, pj) and (pi + di, pj + dj) (di + dj = 1) when none of the
  // four pixels beside both is in R ∪ F.
  for (int pj = 0; pj < ph; ++pj)
    for (int pi = 0; pi < pw; ++pi)
      for (const auto [di, dj] : {std::pair{1, 0}, std::pair{0, 1}}) {
        const int qi = pi + di, qj = pj + dj;
        if (!blocked(pi, pj) || !blocked(qi, qj)) continue;
        const int ei = dj, ej = di;  // across the edge's direction
        if (in_rf(pi + ei, pj + ej) || in_rf(pi - ei, pj - ej) || in_rf(qi + ei, qj + ej) || in_rf(qi - ei, qj - ej))
          continue;
        for (int s = 0; s < kSub; ++s) {
          set(pi, pj, di ? kSub - 1 : s, dj ? kSub - 1 : s, false);
          set(qi, qj, di ? 0 : s, dj ? 0 : s, false);
        }
      }
  keep_seed_component(wd, on, seed);
  rw.stand.assign(on.size(), 0);
  if (!wd.free[std::size_t(seed.second) * wd.w + seed.first]) return rw;
  auto free_of_r = [&](int pi, int pj) {
    return inside(pi, pj) && region[std::size_t(pj) * pw + pi] && cell(pi, pj) == Occupancy::Free;
  };
  for (std::size_t k = 0; k < on.size(); ++k) {
    if (!wd.free[k]) continue;
    const int pi = static_cast<int>(k % wd.w) / kSub, pj = static_cast<int>(k / wd.w) / kSub;
    bool ok = free_of_r(pi, pj);
    for (int dj = -1; dj <= 1 && !ok && cell(pi, pj) == Occupancy::Occupied; ++dj)
      for (int di = -1; di <= 1; ++di) ok = ok || free_of_r(pi + di, pj + dj);
    rw.stand[k] = ok;
  }
  return rw;
}

// `trials` rough worlds (make_rough_world), one pose in each where (M3) lets the robot stand.
void run_rough(const MapCase& m, int trials, int n, Rng& rng, Tally& t) {
  const OccupancyGrid& g = m.grid;
  const MapInterval& map = m.localizer.map();
  const Grid grid(map.outer().bbox(), n);
  for (int trial = 0; trial < trials; ++trial) {
    const auto [si, sj] = sub_pixel_of(g, test::random_point_in(map.inner(), rng));
    if (si < 0 || sj < 0 || si >= g.width * kSub || sj >= g.height * kSub ||
        g.at(si / kSub, g.height - 1 - sj / kSub) != Occupancy::Free) {
      ++t.skipped;
      continue;
    }
    const RoughWorld rw = make_rough_world(g, rng, {si, sj}, m.unknown == UnknownPixels::Obstacle);
    std::vector<std::size_t> cells;
    for (std::size_t k = 0; k < rw.stand.size(); ++k)
      if (rw.stand[k]) cells.push_back(k);
    ASSERT_FALSE(cells.empty()) << g.name << ": the seed's free pixel is where the robot may stand";
    const World& wd = rw.world;
    const std::size_t k = cells[rng.next() % cells.size()];
    const Real u = Real(k % wd.w) + rng.uniform(0.01, 0.99), v = Real(k / wd.w) + rng.uniform(0.01, 0.99);
    const Real theta = rng.uniform(-std::numbers::pi, std::numbers::pi);
    const double sigma = 0.01;
    std::vector<Measurement> ms = turn_readings(wd, u, v, theta);
    for (Measurement& r : ms) r.distance = std::max(0.0, r.distance + 0.9 * rng.uniform(-sigma, sigma));
    LocalizeOptions o;
    o.resolution = n;
    o.tolerance = sigma;
    const Result r = m.localizer.localize(ms, o);
    ASSERT_NE(r.status, Status::BudgetExceeded) << g.name;
    const Point2 at = map_point(g, u, v);
    const double heading = wrap_angle(static_cast<double>(theta) + g.origin_yaw);  // the image's heading, turned
    const bool in = r.cloud.contains(grid.cell_x(at.x), grid.cell_y(at.y), grid.cell_theta(heading));
    EXPECT_TRUE(in) << g.name << " rough world, pose " << at.x << " " << at.y << " " << heading;
    t.in_cloud += in;
    ++t.total;
  }
}

// A 48 × 48 px room at 5 cm for rough worlds: a diagonal wall one pixel thick (8-connected, so the
// free pixels on its two sides touch at corners), a wall two pixels thick, unknown pixels in the
// open and in a corner (up to the outer wall), and speckles.
OccupancyGrid rough_room() {
  OccupancyGrid g = mid_pixel_room();
  g.width = g.height = 48;
  g.name = "room48";
  g.cells.assign(48 * 48, Occupancy::Free);
  for (int r = 0; r < 48; ++r)
    for (int c = 0; c < 48; ++c) {
      const bool border = r == 0 || c == 0 || r == 47 || c == 47;
      const bool diagonal = c == r + 4 && r >= 8 && r < 28;
      const bool thick = (r == 34 || r == 35) && c >= 6 && c < 30;
      const bool speckle = (r == 40 && c == 40) || (r == 41 && c == 41) || (r == 24 && c == 10);
      if (border || diagonal || thick || speckle) g.cells[r * 48 + c] = Occupancy::Occupied;
      const bool blob = r >= 12 && r < 20 && c >= 28 && c < 40, corner = r >= 38 && r < 47 && c >= 28 && c < 47;
      if (blob || corner) g.cells[r * 48 + c] = Occupancy::Unknown;
    }
  return g;
}

TEST(OccupancyWorlds, WallFacesInsideOccupiedPixelsKeepTheTruth) {
  Rng rng(30);
  Tally t;
  run_both(MapCase(mid_pixel_room()), test::scaled(30, 4), test::scaled(30, 4), test::resolution(64, 24), rng, t);
  run_ros_maps({"depot", "tb3_sandbox", "aws_small_warehouse", "warehouse"}, UnknownPixels::MayBeFree,
               ThinWalls::MayHaveGaps, test::scaled(5, 1), test::scaled(3, 1), rng, t);
  if (HasFatalFailure()) return;
  expect_truth_always(t, test::scaled(70, 8));
}

// C6′ (unknown pixels read as obstacles): faces may lie in the unknown pixels bordering free space
// too, and the robot may stand in front of them. The maps with unknown space, and a room whose
// walls are unknown pixels with occupied dots in them.
TEST(OccupancyWorlds, UnknownAsObstacleKeepsTheTruthWhenFacesLieInUnknownPixels) {
  Rng rng(31);
  Tally t;
  OccupancyGrid dotted = mid_pixel_room();
  for (std::size_t p = 0; p < dotted.cells.size(); ++p)
    if (dotted.cells[p] == Occupancy::Occupied && p % 3 != 0) dotted.cells[p] = Occupancy::Unknown;
  run_both(MapCase(dotted, UnknownPixels::Obstacle), test::scaled(20, 4), test::scaled(20, 4), test::resolution(64, 24),
           rng, t);
  run_ros_maps({"tb3_sandbox", "aws_small_warehouse", "warehouse"}, UnknownPixels::Obstacle, ThinWalls::MayHaveGaps,
               test::scaled(4, 1), test::scaled(2, 1), rng, t);
  if (HasFatalFailure()) return;
  expect_truth_always(t, test::scaled(40, 6));
}

// The 20 × 20 px room with a wall one pixel thick across its middle: pixels j = 3 … 16 of column 10.
OccupancyGrid split_room() {
  OccupancyGrid g = mid_pixel_room();
  for (int r = 3; r < 17; ++r) g.cells[r * 20 + 10] = Occupancy::Occupied;
  return g;
}

// C7 (thin walls solid): worlds whose runs of occupied pixels stay whole obstacles (a pixel that
// growth would clear keeps its obstacle) keep the truth when strips bound the rays across them.
// A room whose walls are one pixel thick, with a wall of one pixel across its middle, and the maps.
TEST(OccupancyWorlds, SolidThinWallsKeepTheTruth) {
  Rng rng(32);
  Tally t;
  const OccupancyGrid split = split_room();
  run_both(MapCase(split, UnknownPixels::MayBeFree, ThinWalls::Solid), test::scaled(40, 4), test::scaled(40, 4),
           test::resolution(64, 24), rng, t);
  run_ros_maps({"depot", "tb3_sandbox", "aws_small_warehouse", "warehouse"}, UnknownPixels::MayBeFree, ThinWalls::Solid,
               test::scaled(3, 1), test::scaled(2, 1), rng, t);
  if (HasFatalFailure()) return;
  expect_truth_always(t, test::scaled(80, 8));
  // The strips are there, and they tighten: the split room's middle wall bounds rays across it.
  const MapInterval solid = occupancy_to_map(split, reading(UnknownPixels::MayBeFree, ThinWalls::Solid));
  EXPECT_GE(solid.strips().size(), 2u);
  EXPECT_TRUE(occupancy_to_map(split).strips().empty());
  EXPECT_THROW(parse_thin_walls("thick"), InvalidWorkspace);
  EXPECT_EQ(parse_thin_walls(to_string(ThinWalls::Solid)), ThinWalls::Solid);
}

// C7 gives a run's end pixels no strip: the obstacle may end anywhere inside them. In a world grown
// by a quarter pixel, the split room's middle wall keeps a band of each pixel but its end pixel
// loses its top quarter, and rays through that gap reach the far side of the room; poses that
// shoot through it keep the truth.
TEST(OccupancyWorlds, SolidThinWallsLetRaysPastTheirEnds) {
  const OccupancyGrid split = split_room();
  const Localizer L(occupancy_to_map(split, reading(UnknownPixels::MayBeFree, ThinWalls::Solid)));
  const int n = test::resolution(256, 128);
  const Grid grid(L.map().outer().bbox(), n);
  const Real u = 30, v0 = 67.25;  // column 7.5, in the top quarter of the end pixel j = 16
  const World wd = make_world(split, 1, {int(u), int(v0)}, false, true);
  ASSERT_TRUE(meets_solid_runs(wd));
  int checked = 0;
  for (int s = 0; s < 6; ++s) {
    const Real v = v0 + s * 0.1, theta = -0.004 + 0.0015 * s;
    ASSERT_GT(cast(wd, u, v, std::cos(theta), std::sin(theta)), 10 * kSub) << "the ray should pass the wall's end";
    LocalizeOptions o;
    o.resolution = n;
    o.tolerance = 1e-6;
    const Result r = L.localize(turn_readings(wd, u, v, theta), o);
    const Point2 at = map_point(split, u, v);
    EXPECT_TRUE(r.cloud.contains(grid.cell_x(at.x), grid.cell_y(at.y), grid.cell_theta(double(theta))))
        << "pose " << at.x << " " << at.y;
    ++checked;
  }
  EXPECT_EQ(checked, 6);
}

// (M2) lets each occupied pixel hold a face of its own, and unknown pixels of the robot's region
// be free: rough worlds (make_rough_world), read both ways (C6 and C6′), keep the truth, on grids
// placed as they are and turned by their origin's yaw.
TEST(OccupancyWorlds, RoughFacesOfEachPixelKeepTheTruth) {
  Rng rng(34);
  Tally t;
  for (const UnknownPixels u : {UnknownPixels::MayBeFree, UnknownPixels::Obstacle}) {
    run_rough(MapCase(rough_room(), u), test::scaled(40, 4), test::resolution(64, 24), rng, t);
    run_rough(MapCase(split_room(), u), test::scaled(20, 2), test::resolution(64, 24), rng, t);
    for (const char* name : {"depot", "tb3_sandbox", "aws_small_warehouse", "warehouse"})
      run_rough(ros_map(name, u, ThinWalls::MayHaveGaps), test::scaled(4, 1), test::resolution(128, 32), rng, t);
    // Turned by the origin's yaw and far from the map's origin: the grid's pixels are no longer
    // aligned with the classifier's cells.
    OccupancyGrid turned = rough_room();
    turned.origin_x = 1234.5;
    turned.origin_y = -2345.25;
    turned.origin_yaw = 0.6;
    run_rough(MapCase(turned, u), test::scaled(30, 3), test::resolution(64, 24), rng, t);
    OccupancyGrid depot = read_occupancy_yaml(test::map_path("ros/depot.yaml"));
    depot.origin_yaw = -2.2;
    run_rough(MapCase(depot, u), test::scaled(4, 1), test::resolution(128, 32), rng, t);
    if (HasFatalFailure()) return;
  }
  expect_truth_always(t, test::scaled(200, 16));
}

// A free pixel walled off from the robot's region is free space a ray once reached, and the
// unknown pixels beside it may hold free space too (M2: they lie in its block): W⁺ holds them, and
// not the unknown pixels beyond. A 30 × 20 px grid: the room of mid_pixel_room, a wall two pixels
// thick (columns 19, 20) with one free pixel in it at column 20, and unknown space to the right.
TEST(OccupancyWorlds, UnknownPixelsBesideAWalledOffFreePixelMayHoldFreeSpace) {
  OccupancyGrid g = mid_pixel_room();
  g.width = 30;
  g.cells.assign(30 * 20, Occupancy::Unknown);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 21; ++c) {
      const bool wall = r == 0 || r == 19 || c == 0 || c >= 19;
      g.cells[r * 30 + c] = wall && !(r == 10 && c == 20) ? Occupancy::Occupied : Occupancy::Free;
    }
  const MapInterval map = occupancy_to_map(g);
  // Pixel (column c, image row r) at its centre.
  auto centre = [&](int c, int r) { return Point2{g.origin_x + (c + 0.5) * g.resolution, g.origin_y + (19 - r + 0.5) * g.resolution}; };
  EXPECT_NE(map.outer().locate(centre(20, 10)), Location::Outside);  // the walled-off free pixel
  for (const int r : {9, 10, 11}) EXPECT_NE(map.outer().locate(centre(21, r)), Location::Outside) << "row " << r;
  EXPECT_EQ(map.outer().locate(centre(23, 10)), Location::Outside);
  EXPECT_EQ(map.inner().locate(centre(20, 10)), Location::Outside);  // not the robot's region
}

// A 40 × 40 px room at 5 cm split by a wall one pixel thick (column 26) with a doorway of
// `door` pixels (rows 18 …), and pillars: single pixels and a 2 × 2 block.
OccupancyGrid room_with_doorway(int door) {
  OccupancyGrid g = mid_pixel_room();
  g.width = g.height = 40;
  g.name = "room40";
  g.cells.assign(1600, Occupancy::Free);
  for (int r = 0; r < 40; ++r)
    for (int c = 0; c < 40; ++c) {
      const bool wall = r == 0 || c == 0 || r == 39 || c == 39 || (c == 26 && (r < 18 || r >= 18 + door));
      const bool pillar = (r == 8 && c == 8) || (r == 30 && c == 15) || (r >= 20 && r < 22 && c >= 10 && c < 12);
      if (wall || pillar) g.cells[r * 40 + c] = Occupancy::Occupied;
    }
  return g;
}

OccupancyOptions with_clearance(double clearance, Point2 seed) {
  OccupancyOptions o;
  o.clearance = clearance;
  o.seed = seed;
  return o;
}

// C8 (a clearance): worlds of the grid, with the robot anywhere it keeps that clearance and can
// reach at it from the seed (reach_at_clearance, on the world's own lattice), keep the truth.
TEST(OccupancyWorlds, ClearanceKeepsTheTruth) {
  Rng rng(33);
  Tally t;
  const OccupancyGrid room = room_with_doorway(3);
  const Point2 seed{room.origin_x + 0.9, room.origin_y + 1.3};
  // No trials in front of faces: no point of an occupied pixel keeps a clearance over a pixel.
  for (const double c : {0.06, 0.1, 0.2})
    run_both(MapCase(room, with_clearance(c, seed)), test::scaled(20, 4), 0, test::resolution(64, 24), rng, t);
  // With C6′ and C7 as well: the clearance changes positions only.
  OccupancyOptions all = with_clearance(0.1, seed);
  all.unknown = UnknownPixels::Obstacle;
  all.thin_walls = ThinWalls::Solid;
  run_both(MapCase(room, all), test::scaled(20, 4), 0, test::resolution(64, 24), rng, t);
  const OccupancyGrid depot = read_occupancy_yaml(test::map_path("ros/depot.yaml"));
  run_both(MapCase(depot, with_clearance(0.15, {10, 5})), test::scaled(6, 1), 0, test::resolution(128, 32), rng, t);
  if (HasFatalFailure()) return;
  expect_truth_always(t, test::scaled(66, 10));
}

// What C8 drops: positions within reach of an occupied pixel's every point, and the room behind a
// doorway too narrow to pass at the clearance; a doorway wide enough keeps that room.
TEST(OccupancyWorlds, ClearanceDropsPositionsNearObstaclesAndBehindNarrowDoors) {
  const double res = 0.05;
  const OccupancyGrid narrow = room_with_doorway(3), wide = room_with_doorway(12);
  const Point2 seed{narrow.origin_x + 0.9, narrow.origin_y + 1.3};
  // Map point of pixel (c, r) of the image (row 0 on top), at its centre.
  auto at = [&](double c, double r) { return Point2{narrow.origin_x + (c + 0.5) * res, narrow.origin_y + (39 - r + 0.5) * res}; };
  const MapInterval none = occupancy_to_map(narrow), near = occupancy_to_map(narrow, with_clearance(3.5 * res, seed));
  const Point2 by_pillar = at(9, 8), open_floor = at(18, 12), small_room = at(33, 25);
  EXPECT_TRUE(none.may_stand_at(by_pillar));
  EXPECT_FALSE(near.may_stand_at(by_pillar));  // the pixel beside it: its far corner is √5 pixels away
  EXPECT_TRUE(near.may_stand_at(open_floor));
  EXPECT_TRUE(none.may_stand_at(small_room));
  EXPECT_FALSE(near.may_stand_at(small_room));
  EXPECT_FALSE(near.may_stand_at(at(26, 19)));  // the doorway's middle: the wall's pixels 2 away
  const MapInterval wide_near = occupancy_to_map(wide, with_clearance(3.5 * res, seed));
  EXPECT_TRUE(wide_near.may_stand_at(small_room));
  EXPECT_TRUE(wide_near.may_stand_at(at(26, 23)));
  // The largest region without a seed; a seed nearer than the clearance is refused.
  OccupancyOptions largest;
  largest.clearance = 3.5 * res;
  EXPECT_TRUE(occupancy_to_map(narrow, largest).may_stand_at(open_floor));
  EXPECT_THROW(occupancy_to_map(narrow, with_clearance(3.5 * res, by_pillar)), InvalidWorkspace);
  EXPECT_THROW(occupancy_to_map(narrow, with_clearance(-1, seed)), InvalidWorkspace);
  EXPECT_THROW(occupancy_to_map(narrow, with_clearance(2.0, seed)), InvalidWorkspace);
  EXPECT_NE(near.positions_note().find("from every obstacle"), std::string::npos);
}

// What C6′ adds must be able to fail: read as map_server's meaning, a room closed only by unknown
// pixels leaves rays unbounded beyond them; read as obstacles, they bound every ray within about
// a pixel of the free space.
TEST(OccupancyWorlds, UnknownAsObstacleBoundsRaysThatMayBeFreeWouldNot) {
  OccupancyGrid g = mid_pixel_room();
  g.width = g.height = 40;
  g.cells.assign(1600, Occupancy::Unknown);
  for (int r = 10; r < 30; ++r)
    for (int c = 10; c < 30; ++c) g.cells[r * 40 + c] = Occupancy::Free;
  for (int c = 0; c < 40; ++c) g.cells[c] = g.cells[39 * 40 + c] = Occupancy::Occupied;
  const MapInterval open = occupancy_to_map(g), closed = occupancy_to_map(g, reading_unknown_as(UnknownPixels::Obstacle));
  const double side = g.resolution * 20;
  EXPECT_GT(open.outer().bbox().width(), 1.5 * side);
  EXPECT_LE(closed.outer().bbox().width(), side + 2 * g.resolution + 1e-9);
  EXPECT_LE(closed.outer().bbox().height(), side + 2 * g.resolution + 1e-9);
  EXPECT_NE(closed.positions_note().find("obstacle"), std::string::npos);
  EXPECT_THROW(parse_unknown_pixels("free"), InvalidWorkspace);
  EXPECT_EQ(parse_unknown_pixels(to_string(UnknownPixels::Obstacle)), UnknownPixels::Obstacle);
}

}  // namespace
}  // namespace fdml
