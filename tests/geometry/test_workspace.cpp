#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "fdml/error.hpp"
#include "fdml/geometry/workspace.hpp"
#include "support/cgal_validity.hpp"
#include "io/number.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

// Expects parse_poly(text) to throw E with a message containing every fragment.
template <class E>
void expect_error(const std::string& text, std::initializer_list<std::string> fragments) {
  try {
    parse_poly(text, "room.poly");
    FAIL() << "no error for:\n" << text;
  } catch (const E& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    for (const std::string& f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << "'" << f << "' not in: " << msg;
  }
}

TEST(Workspace, EveryShippedSceneIsValid) {
  for (const std::string& f : test::shipped_maps()) {
    const Workspace w = read_poly(test::map_path(f));
    EXPECT_GT(w.area(), 0) << f;
    EXPECT_GT(signed_area(w.rings()[0]), 0) << f << ": outer ring must be counter-clockwise";
    EXPECT_GE(w.edges().size(), 3u);
  }
}

TEST(Workspace, OrientationIsNormalised) {
  const Workspace w = parse_poly("0 0\n0 4\n4 4\n4 0\n\n1 1\n2 1\n2 2\n1 2\n", "cw.poly");
  ASSERT_EQ(w.rings().size(), 2u);
  EXPECT_GT(signed_area(w.rings()[0]), 0);
  EXPECT_LT(signed_area(w.rings()[1]), 0);
  EXPECT_DOUBLE_EQ(w.area(), 15.0);
  // Free space on the left of every edge: a point just left of each edge's midpoint is inside.
  for (const Edge& e : w.edges()) {
    const double mx = 0.5 * (e.a.x + e.b.x), my = 0.5 * (e.a.y + e.b.y);
    const double nx = -(e.b.y - e.a.y), ny = e.b.x - e.a.x;
    EXPECT_EQ(w.locate({mx + 1e-3 * nx, my + 1e-3 * ny}), Location::Inside);
    EXPECT_EQ(w.locate({mx - 1e-3 * nx, my - 1e-3 * ny}), Location::Outside);
  }
}

TEST(Workspace, PointLocation) {
  const Workspace w = parse_poly("0 0\n4 0\n4 4\n0 4\n\n1 1\n2 1\n2 2\n1 2\n", "r.poly");
  EXPECT_EQ(w.locate({0.5, 0.5}), Location::Inside);
  EXPECT_EQ(w.locate({1.5, 1.5}), Location::Outside);  // in the hole
  EXPECT_EQ(w.locate({1, 1.5}), Location::Boundary);   // on the hole
  EXPECT_EQ(w.locate({4, 4}), Location::Boundary);     // outer vertex
  EXPECT_EQ(w.locate({2, 0}), Location::Boundary);
  EXPECT_EQ(w.locate({5, 1}), Location::Outside);
  EXPECT_EQ(w.locate({-1e-300, 2}), Location::Outside);
  EXPECT_EQ(w.locate({1e-300, 2}), Location::Inside);
  const BBox2 b = w.bbox();
  EXPECT_EQ(b.xmin, 0);
  EXPECT_EQ(b.xmax, 4);
  EXPECT_EQ(b.ymax, 4);
}

TEST(Workspace, ClosedRingsAndCommentsAreAccepted) {
  const Workspace w = parse_poly("# a room\n0 0 # first\n1 0\n1 1\n0 1\n0 0\n", "c.poly");
  EXPECT_EQ(w.rings()[0].size(), 4u);
}

TEST(Workspace, BadInputNamesFileLineAndReason) {
  expect_error<IoError>("0 0\n1 zero\n1 1\n", {"room.poly:2", "non-numeric", "zero"});
  expect_error<IoError>("0 0\n1 nan\n1 1\n", {"room.poly:2", "non-finite"});
  expect_error<IoError>("0 0\n1 inf\n1 1\n", {"room.poly:2", "non-finite"});
  expect_error<IoError>("0 0\n1\n1 1\n", {"room.poly:2", "found one"});
  expect_error<IoError>("0 0\n1 0 3\n1 1\n", {"room.poly:2", "found more"});
  expect_error<IoError>("", {"room.poly", "no vertices"});
  expect_error<IoError>("# only a comment\n\n", {"room.poly", "no vertices"});
  expect_error<InvalidWorkspace>("0 0\n1 0\n", {"room.poly:1", "2 distinct vertices", "at least 3"});
  expect_error<InvalidWorkspace>("0 0\n1 0\n1 0\n1 1\n", {"room.poly:3", "repeated consecutive vertex"});
  expect_error<InvalidWorkspace>("0 0\n2 2\n2 0\n0 2\n", {"room.poly:", "self-intersecting outer ring", "line 1", "line 3"});
  expect_error<InvalidWorkspace>("0 0\n1 0\n2 0\n", {"room.poly:", "zero area"});
  expect_error<InvalidWorkspace>("0 0\n4 0\n4 4\n0 4\n\n5 5\n6 5\n6 6\n", {"room.poly:6", "hole 1 lies outside"});
  expect_error<InvalidWorkspace>("0 0\n4 0\n4 4\n0 4\n\n3 1\n5 1\n5 2\n3 2\n", {"hole 1 crosses or touches the outer ring"});
  expect_error<InvalidWorkspace>("0 0\n4 0\n4 4\n0 4\n\n1 1\n2 1\n2 2\n1 2\n\n1.5 1.5\n3 1.5\n3 3\n1.5 3\n",
                                 {"holes 1 and 2 overlap"});
  expect_error<InvalidWorkspace>("0 0\n8 0\n8 8\n0 8\n\n1 1\n6 1\n6 6\n1 6\n\n2 2\n3 2\n3 3\n2 3\n",
                                 {"holes 2 and 1 overlap", "inside hole 1"});
  expect_error<InvalidWorkspace>("0 0\n4 0\n4 4\n0 4\n\n0 2\n1 1\n1 3\n", {"touches the outer ring"});
  // A spike that folds back onto itself.
  expect_error<InvalidWorkspace>("0 0\n4 0\n4 4\n4 2\n", {"self-intersecting"});
}

// Regressions from fuzzing (tests/fuzz/corpus/poly/regression-*).
TEST(Workspace, FuzzRegressions) {
  // A hole reaching 5.5e16 below a 40 m room: rejected, without overflowing a cell index.
  expect_error<InvalidWorkspace>("0 0\n4 0\n40 4\n\n-6 -0555555555555555555.46\n0 0.33\n10 4\n", {"hole 1"});
  // A valid thin triangle with a far apex has area 0.5 exactly (the double shoelace gave 0).
  const Workspace w = parse_poly("1.0 6066666666666666666\n0 1\n0 0\n", "thin.poly");
  EXPECT_DOUBLE_EQ(w.area(), 0.5);
}

TEST(Workspace, WktReader) {
  const Workspace w = parse_wkt("POLYGON ((0 0, 4 0, 4 4, 0 4, 0 0), (1 1, 2 1, 2 2, 1 2, 1 1))", "m.wkt");
  EXPECT_EQ(w.rings().size(), 2u);
  EXPECT_DOUBLE_EQ(w.area(), 15.0);
  EXPECT_THROW(parse_wkt("LINESTRING (0 0, 1 1)", "m.wkt"), IoError);
  EXPECT_THROW(parse_wkt("POLYGON ((0 0, 1 x))", "m.wkt"), IoError);
  EXPECT_THROW(parse_wkt("POLYGON ((0 0, 2 2, 2 0, 0 2, 0 0))", "m.wkt"), InvalidWorkspace);
  try {
    parse_wkt("POLYGON ((0 0,\n 4 0,\n 4 nan))", "m.wkt");
    FAIL();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("m.wkt:3"), std::string::npos) << e.what();
  }
}

TEST(Workspace, FilesThatAreNotFiles) {
  const std::string dir = ::testing::TempDir() + "/fdml_dir.poly";
  std::filesystem::create_directories(dir);
  EXPECT_THROW(read_poly(dir), IoError);
  EXPECT_THROW(read_poly(::testing::TempDir() + "/does_not_exist.poly"), IoError);
  EXPECT_THROW(load_map(test::map_path("LICENSE.vb-fdml2")), IoError);
}

TEST(Workspace, PolyRoundTrip) {
  const Workspace a = read_poly(test::map_path("lab_lidar.poly"));
  const Workspace b = parse_poly(to_poly(a), "copy.poly");
  ASSERT_EQ(a.rings().size(), b.rings().size());
  EXPECT_EQ(a.rings()[0], b.rings()[0]);
}

// Our exact checks against CGAL's is_valid_polygon_with_holes (which the library no longer
// consults): whatever we accept, CGAL accepts. Rings are random: star-shaped ones (simple), the
// same vertices shuffled (mostly self-intersecting), on a coarse lattice so that touching edges,
// collinear overlaps and shared vertices come up; holes are random triangles and squares that may
// cross the outer ring or each other.
TEST(Workspace, WhatItAcceptsCgalAcceptsOnRandomAndAdversarialRings) {
  std::mt19937_64 rng(20261217);
  std::uniform_int_distribution<int> lattice(-6, 6), count(3, 9), holes(0, 3);
  int accepted = 0, rejected = 0;
  for (int trial = 0; trial < 600; ++trial) {
    std::vector<Ring> rings;
    Ring outer;
    const int n = count(rng);
    for (int v = 0; v < n; ++v) {
      const double a = 2 * 3.14159265358979 * (v + 0.5 * (rng() % 2)) / n, r = 4 + lattice(rng) % 3;
      outer.push_back({std::round(r * std::cos(a)), std::round(r * std::sin(a))});
    }
    if (trial % 3 == 2) std::shuffle(outer.begin(), outer.end(), rng);
    rings.push_back(outer);
    for (int h = holes(rng); h > 0; --h) {
      const double x = lattice(rng) / 2.0, y = lattice(rng) / 2.0, s = 0.5 + (rng() % 3) * 0.5;
      if (rng() % 2)
        rings.push_back({{x, y}, {x + s, y}, {x + s, y + s}, {x, y + s}});
      else
        rings.push_back({{x, y}, {x + s, y}, {x, y + s}});
    }
    Workspace w;
    try {
      w = Workspace::from_rings(rings);
    } catch (const InvalidWorkspace&) {
      ++rejected;
      continue;
    }
    ++accepted;
    EXPECT_TRUE(cgal_is_valid_polygon_with_holes(w.rings())) << "trial " << trial << ": accepted, but CGAL rejects it";
  }
  // Both kinds came up often enough to mean something.
  EXPECT_GT(accepted, 100);
  EXPECT_GT(rejected, 100);
}

// Map files are read with std::from_chars (the process locale cannot turn "1.5" into 1), keeping
// what strtod accepted: a leading '+', "nan"/"inf", and overflow to infinity, underflow to 0.
TEST(Workspace, NumbersInMapFilesIgnoreTheLocale) {
  auto parse = [](const std::string& t, double& v) {
    return static_cast<std::size_t>(detail::parse_number(t.data(), t.data() + t.size(), v) - t.data());
  };
  double v = 0;
  EXPECT_EQ(parse("1.5", v), 3u);
  EXPECT_EQ(v, 1.5);
  EXPECT_EQ(parse("+2.25e1", v), 7u);
  EXPECT_EQ(v, 22.5);
  EXPECT_EQ(parse("-0.125", v), 6u);
  EXPECT_EQ(v, -0.125);
  EXPECT_EQ(parse("1e999", v), 5u);
  EXPECT_EQ(v, std::numeric_limits<double>::infinity());
  EXPECT_EQ(parse("-1e999", v), 6u);
  EXPECT_EQ(v, -std::numeric_limits<double>::infinity());
  EXPECT_EQ(parse("1e-999", v), 6u);
  EXPECT_EQ(v, 0.0);
  EXPECT_EQ(parse("nan", v), 3u);
  EXPECT_TRUE(std::isnan(v));
  EXPECT_EQ(parse("1,5", v), 1u) << "a decimal comma is not a decimal point";
  EXPECT_EQ(parse("x", v), 0u);
  EXPECT_EQ(parse("+", v), 0u);
  EXPECT_EQ(parse("+-1", v), 0u);
  const Workspace w = parse_poly("0 0\n+4 0\n4 4e0\n0 4.0\n", "plus.poly");
  EXPECT_EQ(w.bbox().xmax, 4.0);
  expect_error<IoError>("0 0\n4,5 0\n4 4\n", {"room.poly:2", "non-numeric", "4,5"});
}

TEST(SceneGenerator, SeededAndValid) {
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    SceneOptions o;
    o.holes = static_cast<int>(seed % 4);
    const Workspace w = generate_scene(seed, o);
    EXPECT_EQ(w.rings().size(), 1u + o.holes);
    EXPECT_EQ(w.rings()[0].size(), 70u);
    EXPECT_EQ(generate_scene(seed, o).rings()[0], w.rings()[0]) << "not deterministic";
    EXPECT_LT(w.bbox().width(), 3.01);
  }
}

// Dense holes: each hole is placed only where it is valid (the whole scene is validated again),
// and a request that cannot be met fails with a message instead of searching for minutes.
TEST(SceneGenerator, ManyHolesAreValidAndImpossibleRequestsFail) {
  SceneOptions o;
  o.holes = 25;
  const Workspace w = generate_scene(4, o);
  ASSERT_EQ(w.rings().size(), 26u);
  EXPECT_NO_THROW(Workspace::from_rings(w.rings()));
  o.hole_radius = 0.6;
  o.holes = 12;
  EXPECT_THROW(generate_scene(4, o), InvalidWorkspace);
  for (const auto& [field, value] : std::vector<std::pair<int SceneOptions::*, int>>{
           {&SceneOptions::vertices, 2}, {&SceneOptions::vertices, kMaxSceneVertices + 1},
           {&SceneOptions::holes, -1}, {&SceneOptions::holes, kMaxSceneHoles + 1}, {&SceneOptions::hole_vertices, 2}}) {
    SceneOptions bad;
    bad.*field = value;
    EXPECT_THROW(generate_scene(1, bad), InvalidWorkspace) << value;
  }
  for (const double radius : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity(), 1e-101, 1e101}) {
    SceneOptions bad;
    bad.mean_radius = radius;
    EXPECT_THROW(generate_scene(1, bad), InvalidWorkspace) << radius;
  }
  // The extremes of the allowed radii still give valid scenes, holes included.
  for (const double radius : {1e-100, 1e100}) {
    SceneOptions tiny_or_huge;
    tiny_or_huge.mean_radius = radius;
    tiny_or_huge.holes = 2;
    const Workspace s = generate_scene(3, tiny_or_huge);
    EXPECT_EQ(s.rings().size(), 3u) << radius;
    EXPECT_NEAR(s.bbox().width() / radius, 2.0, 1.0) << radius;
  }
}

}  // namespace
}  // namespace fdml
