// Hostile inputs: each gets the error (or status) it should, and nothing crashes, hangs or
// allocates what it cannot hold.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "fdml/cspace/grid.hpp"
#include "fdml/error.hpp"
#include "fdml/io/map.hpp"
#include "fdml/io/measurements.hpp"
#include "fdml/localize/localizer.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

template <class E>
std::string error_of(auto&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "<no error>";
}

Measurement reading(double dtheta, double d) {
  Measurement m;
  m.motion = {0, 0, dtheta};
  m.distance = d;
  return m;
}

TEST(Hostile, ExtremeCoordinates) {
  EXPECT_EQ(error_of<InvalidWorkspace>([] { parse_poly("0 0\n1e300 0\n1e300 1e300\n0 1e300\n", "big.poly"); }),
            "big.poly:2: coordinate magnitude above 1e150 (squared distances would overflow)");
  EXPECT_EQ(error_of<InvalidWorkspace>([] { parse_poly("0 0\n1e-300 0\n1e-300 1e-300\n0 1e-300\n", "tiny.poly"); }),
            "tiny.poly: workspace extent below 1e-100 (squared distances would underflow)");
  // Far from the origin but sane: accepted, oriented exactly.
  const Workspace far = parse_poly("1e12 1e12\n1e12 1.000000000001e12\n1.000000000001e12 1.000000000001e12\n", "far.poly");
  EXPECT_GT(far.area(), 0);
  EXPECT_EQ(error_of<InvalidMeasurement>([] { parse_measurements(R"({"measurements": [{"motion": [0,0,0], "distance": 1e200}]})", "m.json"); }),
            "m.json: measurements[0].distance: above 1e150 (squared distances would overflow)");
  // Motions: a move whose square overflows tripped a CGAL assertion, a turn of 1e18 rad a failed
  // heading-table check; both are refused with the file's name, and by the localizer itself.
  EXPECT_EQ(error_of<InvalidMeasurement>([] { parse_measurements(R"({"measurements": [{"motion": [1e200,0,0], "distance": 1}]})", "m.json"); }),
            "m.json: measurements[0].motion: a move above 1e150 (squared distances would overflow)");
  EXPECT_EQ(error_of<InvalidMeasurement>([] { parse_measurements(R"({"measurements": [{"motion": [0,-1e151,0], "distance": 1}]})", "m.json"); }),
            "m.json: measurements[0].motion: a move above 1e150 (squared distances would overflow)");
  EXPECT_EQ(error_of<InvalidMeasurement>([] { parse_measurements(R"({"measurements": [{"motion": [0,0,1e18], "distance": 1}]})", "m.json"); }),
            "m.json: measurements[0].motion: a turn above 1e6 rad");
  const Localizer L(parse_poly("0 0\n2 0\n2 2\n0 2\n", "sq.poly"));
  LocalizeOptions o;
  o.resolution = 16;
  Measurement far_move = reading(0, 1), big_turn = reading(-2e6, 1);
  far_move.motion.dx = 1e200;
  EXPECT_EQ(error_of<InvalidMeasurement>([&] { L.localize({reading(0, 1), far_move}, o); }), "measurements[1].motion: a move above 1e150");
  EXPECT_EQ(error_of<InvalidMeasurement>([&] { L.localize({big_turn}, o); }), "measurements[0].motion: a turn above 1e6 rad");
  // Large turns that are allowed still localize, wrapped or not the same.
  const Result a = L.localize({reading(0, 1), reading(1, 1.2)}, o);
  const Result b = L.localize({reading(0, 1), reading(1 + 2 * std::numbers::pi * 1000, 1.2)}, o);
  EXPECT_GT(a.cloud.size(), 0u);
  EXPECT_EQ(a.components, b.components);
}

TEST(Hostile, DegenerateRings) {
  EXPECT_EQ(error_of<InvalidWorkspace>([] { parse_poly("0 0\n1 0\n1 0\n1 1\n", "r.poly"); }),
            "r.poly:3: repeated consecutive vertex");
  EXPECT_EQ(error_of<InvalidWorkspace>([] { parse_poly("0 0\n1 1\n2 2\n", "z.poly"); }), "z.poly:1: outer ring has zero area");
  EXPECT_EQ(error_of<InvalidWorkspace>([] { parse_poly("0 0\n4 0\n4 4\n0 4\n\n0 2\n1 1\n1 3\n", "t.poly"); }),
            "t.poly:6: hole 1 crosses or touches the outer ring (edges at line 4 and line 6)");
}

TEST(Hostile, HundredThousandVertexPolygonIsValidatedQuickly) {
  std::string text;
  const int n = test::reduced() ? 2000 : 100000;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * std::numbers::pi * i / n, r = 1 + 0.001 * std::sin(37.0 * a);
    text += std::to_string(r * std::cos(a)) + " " + std::to_string(r * std::sin(a)) + "\n";
  }
  const auto t0 = std::chrono::steady_clock::now();
  const Workspace w = parse_poly(text, "many.poly");
  EXPECT_EQ(w.edges().size(), static_cast<std::size_t>(n));
  const Localizer L(w);
  LocalizeOptions o;
  o.resolution = 64;
  o.time_budget_ms = 1e9;  // the sanitizers slow this down many times; the answer must still come
  const Result r = L.localize({reading(0, 0.9), reading(std::numbers::pi / 2, 0.9)}, o);
  EXPECT_NE(r.status, Status::BudgetExceeded);
  std::printf("%d-vertex polygon: validated and localized in %.1f s\n", n,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

TEST(Hostile, QueriesThatCannotOrNeedNotSucceed) {
  const Workspace w = parse_poly("0 0\n2 0\n2 2\n0 2\n", "room.poly");
  const Localizer L(w);
  LocalizeOptions o;
  o.resolution = 64;
  // Mutually inconsistent readings: 1.9 m ahead and 1.9 m behind in a 2 m room.
  const Result r = L.localize({reading(0, 1.9), reading(std::numbers::pi, 1.9)}, o);
  EXPECT_EQ(r.status, Status::Inconsistent);
  EXPECT_TRUE(r.cloud.empty());
  // A tolerance larger than the room: every pose fits; a valid, large answer, not an error.
  o.tolerance = 10;
  const Result all = L.localize({reading(0, 1.0)}, o);
  EXPECT_EQ(all.status, Status::Unique);
  EXPECT_GT(all.cloud.size(), 64u * 64 * 60);
  // Resolution 100,000: refused before allocating its tables.
  o.tolerance = 0;
  o.resolution = 100000;
  EXPECT_NE(error_of<ResourceLimit>([&] { L.localize({reading(0, 1.0)}, o); }).find("over the memory budget"),
            std::string::npos);
  // One reading at n = 1024 with a small budget: the budget decides, no out-of-memory.
  o.resolution = 1024;
  o.memory_budget_mib = 64;
  EXPECT_EQ(L.localize({reading(0, 1.0)}, o).status, Status::BudgetExceeded);
}

TEST(Hostile, FilesThatAreNotText) {
  EXPECT_NE(error_of<IoError>([] { parse_poly(std::string("\xff\xfe\x00\x01", 4), "bin.poly"); }).find("bin.poly:1:"),
            std::string::npos);
  EXPECT_NE(error_of<IoError>([] { parse_measurements("{\"measurements\": \"\xff\"}", "u.json"); }).find("u.json:1: malformed JSON"),
            std::string::npos);
  EXPECT_EQ(error_of<IoError>([] { parse_poly("", "empty.poly"); }), "empty.poly: no vertices found (empty map file)");
  EXPECT_NE(error_of<IoError>([] { read_measurements(::testing::TempDir()); }).find("is a directory"), std::string::npos);
}

}  // namespace
}  // namespace fdml

namespace fdml {
namespace {

// A square room of side `side` with its lower-left corner at (x0, y0).
Workspace room_at(double x0, double y0, double side) {
  char buf[512];
  std::snprintf(buf, sizeof buf, "%.17g %.17g\n%.17g %.17g\n%.17g %.17g\n%.17g %.17g\n", x0, y0, x0 + side, y0,
                x0 + side, y0 + side, x0, y0 + side);
  return parse_poly(buf, "room.poly");
}

// The grid's cells must stay resolvable in doubles at the map's coordinates (Grid::max_cells):
// finer grids are refused with the figures, and grids just within the limit keep the truth, at
// both ends of the coordinates that maps may have.
TEST(Hostile, GridsFinerThanTheArithmeticResolvesAreRefused) {
  const Localizer far(room_at(1e12, -1e12, 4));
  LocalizeOptions o;
  o.resolution = 64;
  const std::string msg = error_of<InvalidWorkspace>([&] { far.localize({reading(0, 1), reading(1, 1)}, o); });
  EXPECT_NE(msg.find("room.poly: 64 cells per axis make a cell of 0.0625 x 0.0625, finer than the double arithmetic "
                     "resolves at coordinates up to 1e+12"),
            std::string::npos)
      << msg;
  const Localizer tiny_far(room_at(1e-80, 1e-80, 1e-90));
  EXPECT_NE(error_of<InvalidWorkspace>([&] { tiny_far.localize({reading(0, 1e-91)}, o); }).find("finer than the double"),
            std::string::npos);
  Rng rng(7);
  struct Case {
    double x0, side;
    int n;
  };
  // Within the limit: 4 m rooms at 1e6 (map coordinates in UTM) and at 1e8 with n = 32, and a
  // room of 1e-90 at the origin.
  for (const Case c : {Case{1e6, 4, 128}, Case{1e8, 4, 32}, Case{0, 1e-90, 64}}) {
    const Workspace w = room_at(c.x0, c.x0, c.side);
    ASSERT_GE(Grid::max_cells(w.bbox()), c.n);
    const Localizer L(w);
    const RayShooter shooter(w);
    o.resolution = c.n;
    o.tolerance = 1e-6 * c.side;
    for (int t = 0; t < 20; ++t) {
      const Point2 p = test::random_point_in(w, rng);
      const Pose<double> q{p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
      const Result r = L.localize(test::readings(shooter, q, test::rotations(4)), o);
      const Grid g(w.bbox(), c.n);
      EXPECT_TRUE(r.cloud.contains(g.cell_x(q.x), g.cell_y(q.y), g.cell_theta(q.theta)))
          << c.x0 << " " << c.side << " pose " << q.x << " " << q.y << " " << q.theta;
    }
  }
}

}  // namespace
}  // namespace fdml
