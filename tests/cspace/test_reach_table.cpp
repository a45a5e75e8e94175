// The map's table of where h may reach (proofs/04 C10): for every fan, the bins its cells mark
// hold the length of every ray of the fan, by a ray caster of this file's own; fans that nest in
// the table's cells find them alone; and queries with the table keep a subset of the voxels that
// hold the truth.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <numbers>
#include <sstream>

#include "cspace/enclosure.hpp"
#include "cspace/list_index.hpp"
#include "cspace/reach_table.hpp"
#include "fdml/interval/trig_table.hpp"
#include "support/map_edges.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

using detail::EdgeData;
using test::MapEdges;
using test::ray_hit;
using detail::ReachTable;

// The length of the ray to the first of the segments it meets (∞ if none).
double first_stop(Point2 p, long double phi, const std::vector<Edge>& segments) {
  long double best = INFINITY;
  for (const Edge& e : segments)
    if (const long double t = ray_hit(p, phi, e.a, e.b); t >= 0) best = std::min(best, t);
  return static_cast<double>(best);
}

ReachTable table_of(const MapInterval& m, const MapEdges& e, const detail::ListIndex* index, ReachTable::Options o) {
  return ReachTable(e.outer, m.outer(), m.exact() ? nullptr : &e.inner, m.exact() ? nullptr : &e.entry,
                    m.exact() ? nullptr : &m.inner(), index, o);
}

// Every ray of a fan, from a position of W⁺ (with its walls) or of W⁻, both of them worlds that the
// map allows, has its length in a bin the fan's cells mark. The fans: boxes aligned with the
// table's cells and sectors (where its widening lets a fan find one cell), and boxes of any size
// and place, some over the map's edge.
TEST(ReachTable, MarksHoldTheLengthOfEveryRayOfEveryFan) {
  long rays = 0, aligned_fans = 0;
  for (const test::IndexScene& sc : test::index_scenes()) {
    const MapInterval& m = sc.map;
    ASSERT_TRUE(m.strips().empty());
    RoundingGuard guard;
    const MapEdges e(m);
    const detail::ListIndex index(e.outer, m.exact() ? nullptr : &e.inner, m.exact() ? nullptr : &e.entry,
                                  m.outer().bbox(), {});
    std::vector<Edge> outer_stops = m.outer().edges();
    for (const Edge& w : m.walls()) outer_stops.push_back(w);
    const BBox2& box = m.outer().bbox();
    // A power of two, and counts that leave partial blocks at the map's edges.
    for (const ReachTable::Options o : {ReachTable::Options{32, 16}, ReachTable::Options{21, 13}}) {
      const ReachTable table = table_of(m, e, &index, o);
      ASSERT_FALSE(table.empty());
      const HeadingTable headings = make_heading_table(o.sectors, 0, 0, 0, 0);
      Rng rng(17);
      for (int f = 0; f < test::scaled(600, 60); ++f) {
        detail::Fan fan;
        double x0, x1, y0, y1, from, width;
        if (f % 2 == 0) {
          // 1-2 cells and 1-2 sectors, on the table's boundaries.
          const int i = static_cast<int>(rng.next() % o.cells), j = static_cast<int>(rng.next() % o.cells);
          const int s = static_cast<int>(rng.next() % o.sectors);
          const int wi = 1 + static_cast<int>(rng.next() % 2), ws = 1 + static_cast<int>(rng.next() % 2);
          const Grid g(box, o.cells);
          x0 = g.x_lo(i), x1 = g.x_hi(std::min(i + wi, o.cells)), y0 = g.y_lo(j), y1 = g.y_hi(std::min(j + wi, o.cells));
          fan.px = Interval(x0, x1), fan.py = Interval(y0, y1);
          fan.set_cone(headings.cw[s], headings.ccw[(s + ws - 1) % o.sectors]);
          from = -std::numbers::pi + 2 * std::numbers::pi * s / o.sectors;
          width = 2 * std::numbers::pi * ws / o.sectors;
          ++aligned_fans;
        } else {
          const double cw = rng.uniform(0, 3) * box.width() / o.cells, ch = rng.uniform(0, 3) * box.height() / o.cells;
          x0 = rng.uniform(box.xmin - cw, box.xmax), y0 = rng.uniform(box.ymin - ch, box.ymax);
          x1 = x0 + cw, y1 = y0 + ch;
          from = rng.uniform(-std::numbers::pi, std::numbers::pi);
          width = rng.uniform(0, 3) * 2 * std::numbers::pi / o.sectors;
          fan.px = Interval(x0, x1), fan.py = Interval(y0, y1);
          fan.set_cone({std::cos(from), std::sin(from)}, {std::cos(from + width), std::sin(from + width)});
        }
        const std::uint64_t marks = table.marks(fan);
        for (int r = 0; r < 40; ++r) {
          const Point2 p{rng.uniform(x0, x1), rng.uniform(y0, y1)};
          // Inside the cone, a third of them near each end.
          const double along = r % 3 == 0 ? rng.uniform(1e-9, 1e-3) : r % 3 == 1 ? rng.uniform(1 - 1e-3, 1 - 1e-9) : rng.uniform(0, 1);
          const long double phi = from + width * along;
          const bool in_outer = m.outer().locate(p) == Location::Inside;
          const bool in_inner = !m.exact() && m.inner().locate(p) == Location::Inside;
          if (in_outer) {
            const double h = first_stop(p, phi, outer_stops);
            ++rays;
            ASSERT_TRUE(marks & table.bins(h, h)) << sc.name << " (" << o.cells << " x " << o.sectors << "): the ray from ("
                                                  << p.x << ", " << p.y << ") at " << static_cast<double>(phi)
                                                  << " stops at " << h << " on W+, in no bin the fan marks";
          }
          if (in_inner) {
            const double h = first_stop(p, phi, m.inner().edges());
            ++rays;
            ASSERT_TRUE(marks & table.bins(h, h)) << sc.name << ": the ray from (" << p.x << ", " << p.y << ") at "
                                                  << static_cast<double>(phi) << " leaves W- at " << h
                                                  << ", in no bin the fan marks";
          }
        }
      }
    }
  }
  EXPECT_GT(rays, test::scaled(60000, 3000));
  EXPECT_GT(aligned_fans, test::scaled(1500, 150));
}

// A fan that nests in one cell and one sector looks that cell up alone: its marks are no more than
// those of a point of the cell, and the same for every fan inside it.
TEST(ReachTable, AFanInsideOneCellFindsThatCellAlone) {
  const MapInterval m(generate_scene(31, [] {
    SceneOptions o;
    o.vertices = 40;
    o.holes = 4;
    return o;
  }()));
  RoundingGuard guard;
  const MapEdges e(m);
  const ReachTable::Options o{32, 16};
  const ReachTable table = table_of(m, e, nullptr, o);
  const HeadingTable headings = make_heading_table(o.sectors, 0, 0, 0, 0);
  const Grid g(m.outer().bbox(), o.cells);
  const HeadingTable query = make_heading_table(4 * o.sectors, 0, 0, 0, 0);
  const Grid fine(m.outer().bbox(), 2 * o.cells);
  Rng rng(5);
  int differ = 0;
  for (int t = 0; t < 500; ++t) {
    const int i = static_cast<int>(rng.next() % o.cells), j = static_cast<int>(rng.next() % o.cells);
    const int s = static_cast<int>(rng.next() % o.sectors);
    detail::Fan cell;
    cell.px = Interval(g.x_lo(i), g.x_hi(i + 1)), cell.py = Interval(g.y_lo(j), g.y_hi(j + 1));
    cell.set_cone(headings.cw[s], headings.ccw[s]);
    const std::uint64_t whole = table.marks(cell);
    // A cell of a grid twice as fine and a quarter sector, inside it: the same cell, looked up alone.
    const int a = 2 * i + static_cast<int>(rng.next() % 2), b = 2 * j + static_cast<int>(rng.next() % 2);
    const int k = 4 * s + static_cast<int>(rng.next() % 4);
    detail::Fan part;
    part.px = Interval(fine.x_lo(a), fine.x_hi(a + 1)), part.py = Interval(fine.y_lo(b), fine.y_hi(b + 1));
    part.set_cone(query.cw[k], query.ccw[k]);
    EXPECT_EQ(table.marks(part), whole) << "cell " << i << ", " << j << ", sector " << s;
    // The cell and its neighbour across the sector's edge: a superset, and mostly more.
    detail::Fan two = cell;
    two.set_cone(headings.cw[s], headings.ccw[(s + 1) % o.sectors]);
    const std::uint64_t both = table.marks(two);
    EXPECT_EQ(both & whole, whole);
    differ += both != whole;
  }
  EXPECT_GT(differ, 50) << "neighbouring sectors should often mark other bins";
}

// Bins: a distance's bin is one bit; an interval's bins are those of its distances, from its lower
// end's to its upper end's; ∞ has a bin of its own.
TEST(ReachTable, AnIntervalsBinsAreThoseOfItsDistances) {
  const MapInterval m(read_poly(test::map_path("square_room_2m.poly")));
  RoundingGuard guard;
  const MapEdges e(m);
  const ReachTable table = table_of(m, e, nullptr, {8, 8});
  Rng rng(9);
  const double far = 10 * std::hypot(m.outer().bbox().width(), m.outer().bbox().height());
  for (int t = 0; t < 20000; ++t) {
    const double a = rng.uniform(0, far) * std::pow(rng.uniform(0, 1), 6), b = a + rng.uniform(0, far) * std::pow(rng.uniform(0, 1), 6);
    const std::uint64_t ab = table.bins(a, b);
    ASSERT_EQ(std::popcount(table.bins(a, a)), 1);
    for (int u = 0; u < 4; ++u) {
      const double c = rng.uniform(a, b);
      ASSERT_TRUE(ab & table.bins(c, c)) << a << " <= " << c << " <= " << b;
    }
    // Contiguous, from a's bin to b's.
    const int lo = std::countr_zero(table.bins(a, a)), hi = std::countr_zero(table.bins(b, b));
    ASSERT_EQ(std::popcount(ab), hi - lo + 1);
    ASSERT_EQ(std::countr_zero(ab), lo);
  }
  constexpr double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(table.bins(inf, inf), std::uint64_t{1} << 63);
  EXPECT_EQ(table.bins(2, 1), 0u);
  EXPECT_EQ(table.bins(0, inf), ~std::uint64_t{0});
  EXPECT_TRUE(table.bins(std::nan(""), 1) & table.bins(0, 0)) << "a NaN lower end counts as 0";
}

// The table is a function of the map and the options alone.
TEST(ReachTable, TheSameWhateverTheThreadCount) {
  const MapInterval m = load_map_interval(test::map_path("ros/tb3_sandbox.yaml"));
  std::uint64_t sums[2] = {0, 0};
  for (int run = 0; run < 2; ++run) {
    tbb::global_control threads(tbb::global_control::max_allowed_parallelism, run == 0 ? 1 : 4);
    RoundingGuard guard;
    const MapEdges e(m);
    const ReachTable table = table_of(m, e, nullptr, {24, 16});
    Rng rng(21);
    const BBox2& box = m.outer().bbox();
    for (int t = 0; t < 3000; ++t) {
      detail::Fan fan;
      const double x = rng.uniform(box.xmin, box.xmax), y = rng.uniform(box.ymin, box.ymax), r = rng.uniform(0, 0.5);
      const double from = rng.uniform(-3.2, 3.2);
      fan.px = Interval(x, x + r), fan.py = Interval(y, y + r);
      fan.set_cone({std::cos(from), std::sin(from)}, {std::cos(from + 0.2), std::sin(from + 0.2)});
      sums[run] = sums[run] * 1000003 + table.marks(fan);
    }
  }
  EXPECT_EQ(sums[0], sums[1]);
}

// Written and read back, a table gives the same marks; bytes of another key, cut short, with bytes
// after them or with one byte changed are refused, and the table read into is left as it was.
TEST(ReachTable, WrittenBytesAreReadBackOrRefused) {
  const MapInterval m = load_map_interval(test::map_path("ros/tb3_sandbox.yaml"));
  RoundingGuard guard;
  const MapEdges e(m);
  const ReachTable table = table_of(m, e, nullptr, {24, 16});
  std::ostringstream out;
  table.write(out, 42);
  const std::string bytes = out.str();
  auto read = [&](const std::string& b, std::uint64_t key, ReachTable& t, std::string& why,
                  ReachTable::Options o = {24, 16}) {
    std::istringstream in(b);
    return ReachTable::read(in, key, m.outer().bbox(), o, t, why);
  };
  ReachTable back;
  std::string why;
  ASSERT_TRUE(read(bytes, 42, back, why)) << why;
  EXPECT_EQ(back.bytes(), table.bytes());
  Rng rng(4);
  const BBox2& box = m.outer().bbox();
  for (int t = 0; t < 2000; ++t) {
    detail::Fan fan;
    const double x = rng.uniform(box.xmin, box.xmax), y = rng.uniform(box.ymin, box.ymax), from = rng.uniform(-3.2, 3.2);
    fan.px = Interval(x, x + 0.3), fan.py = Interval(y, y + 0.3);
    fan.set_cone({std::cos(from), std::sin(from)}, {std::cos(from + 0.3), std::sin(from + 0.3)});
    ASSERT_EQ(back.marks(fan), table.marks(fan));
  }
  ReachTable untouched;
  EXPECT_FALSE(read(bytes, 43, untouched, why));
  EXPECT_NE(why.find("another map"), std::string::npos) << why;
  EXPECT_FALSE(read(bytes.substr(0, bytes.size() - 8), 42, untouched, why));
  EXPECT_NE(why.find("damaged"), std::string::npos) << why;
  EXPECT_FALSE(read(bytes + "x", 42, untouched, why));
  EXPECT_FALSE(read(bytes.substr(0, 20), 42, untouched, why));
  for (const std::size_t at : {bytes.size() / 2, std::size_t{44}, bytes.size() - 1}) {
    std::string changed = bytes;
    changed[at] = static_cast<char>(changed[at] ^ 0x10);
    EXPECT_FALSE(read(changed, 42, untouched, why)) << "byte " << at;
    EXPECT_NE(why.find("checksum"), std::string::npos) << why;
  }
  EXPECT_FALSE(read("FDMLIDX\n", 42, untouched, why));
  // A whole file of the right key, read for other options, is not used.
  EXPECT_FALSE(read(bytes, 42, untouched, why, {24, 8}));
  EXPECT_NE(why.find("not this map's"), std::string::npos) << why;
  EXPECT_TRUE(untouched.empty());
}

// With the table, a query keeps a subset of the voxels it keeps without (the table only drops
// boxes), and the truth stays in the cloud: exact readings and ±1 cm noise, polygons and a grid,
// turns in place and moves.
TEST(ReachTable, QueriesKeepASubsetThatHoldsTheTruth) {
  const MapInterval depot = load_map_interval(test::map_path("ros/depot.yaml"));
  SceneOptions holes;
  holes.vertices = 40;
  holes.holes = 4;
  const Workspace generated = generate_scene(31, holes), lab = read_poly(test::map_path("lab_lidar.poly"));
  std::vector<std::pair<std::string, const Workspace*>> polygons{{"lab_lidar", &lab}, {"generated, holes", &generated}};
  Rng rng(33);
  long fewer = 0, trials = 0;
  // The world the readings come from: the polygon, or the grid's free pixels (W⁻, whose faces lie
  // on the occupied pixels' edges, as C6 allows).
  auto check = [&](const std::string& name, const Localizer& L, const Workspace& world, int n) {
    const RayShooter shooter(world);
    for (int t = 0; t < test::scaled(12, 3); ++t) {
      const Point2 p = test::random_point_in(world, rng);
      const Pose<double> q{p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
      std::vector<Motion<double>> gs = test::rotations(6);
      if (t % 3 == 2) gs[3] = {0.2 * std::cos(0.3 * t), 0.2 * std::sin(0.3 * t), gs[3].dtheta};
      std::vector<Measurement> ms = test::readings(shooter, q, gs);
      bool finite = true;
      for (Measurement& mm : ms) {
        finite = finite && std::isfinite(mm.distance);
        if (t % 2) mm.distance = std::max(0.0, mm.distance + rng.uniform(-0.01, 0.01));
      }
      if (!finite) continue;
      LocalizeOptions o;
      o.resolution = n;
      o.tolerance = 0.01;
      const Result with = L.localize(ms, o);
      o.reach_table = false;
      const Result without = L.localize(ms, o);
      ASSERT_NE(with.status, Status::BudgetExceeded);
      ++trials;
      const std::vector<std::uint64_t>& a = with.cloud.keys();
      const std::vector<std::uint64_t>& b = without.cloud.keys();
      ASSERT_TRUE(std::includes(b.begin(), b.end(), a.begin(), a.end())) << name << ": a voxel kept only with the table";
      fewer += a.size() < b.size();
      const Grid g(L.map().outer().bbox(), n);
      ASSERT_TRUE(with.cloud.contains(g.cell_x(q.x), g.cell_y(q.y), g.cell_theta(q.theta))) << name << ": the truth (" << q.x << ", " << q.y << ", " << q.theta
                                          << ") is not in the cloud";
    }
  };
  for (const auto& [name, w] : polygons) check(name, Localizer(*w), *w, test::resolution(128, 48));
  check("depot grid", Localizer(depot), depot.inner(), test::resolution(160, 48));
  EXPECT_GT(trials, test::scaled(30, 6));
  std::printf("%ld trials, %ld with fewer voxels\n", trials, fewer);
}

}  // namespace
}  // namespace fdml
