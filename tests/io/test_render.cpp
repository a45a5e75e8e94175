// Pictures: the SVG is well-formed XML with the expected elements, its projected cloud covers the
// truth, and the meshes' headers and counts match the clouds.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <numbers>
#include <regex>
#include <sstream>

#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/error.hpp"
#include "fdml/io/render.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

// Minimal well-formedness check: balanced, properly nested tags, quoted attributes, no stray '<'.
bool well_formed(const std::string& x, std::string& why) {
  std::vector<std::string> stack;
  std::size_t i = 0;
  while ((i = x.find('<', i)) != std::string::npos) {
    if (x.compare(i, 4, "<!--") == 0) {
      i = x.find("-->", i);
      if (i == std::string::npos) return why = "unterminated comment", false;
      continue;
    }
    const std::size_t end = x.find('>', i);
    if (end == std::string::npos) return why = "unterminated tag", false;
    std::string tag = x.substr(i + 1, end - i - 1);
    if (tag.find('<') != std::string::npos) return why = "'<' inside a tag", false;
    if (std::count(tag.begin(), tag.end(), '"') % 2) return why = "unbalanced quotes in <" + tag + ">", false;
    if (tag[0] == '?') {
    } else if (tag[0] == '/') {
      if (stack.empty() || stack.back() != tag.substr(1)) return why = "mismatched </" + tag.substr(1) + ">", false;
      stack.pop_back();
    } else if (tag.back() != '/') {
      stack.push_back(tag.substr(0, tag.find_first_of(" \n\t")));
    }
    i = end + 1;
  }
  if (!stack.empty()) return why = "unclosed <" + stack.back() + ">", false;
  return true;
}

std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}

class RenderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    SceneOptions o;
    o.holes = 2;
    w = generate_scene(9, o);
    const RayShooter s(w);
    const Localizer L(w);
    Rng rng(3);
    const Point2 p = test::random_point_in(w, rng);
    truth = {p.x, p.y, 0.4};
    const std::vector<Measurement> ms = test::readings(s, truth, test::rotations(4));
    LocalizeOptions o64;
    o64.resolution = 64;
    r = L.localize(ms, o64);
    in.workspace = &w;
    in.cloud = r.cloud;
    in.estimates = r.estimates;
    in.truth = truth;
    in.readings = ms;
    LocalizeOptions o24;
    o24.resolution = 24;
    for (const Measurement& m : ms) in.preimages.push_back(L.localize({m}, o24).cloud);
  }
  Workspace w = read_poly(test::map_path("square_room_2m.poly"));
  Pose<double> truth;
  Result r;
  RenderInput in;
};

TEST_F(RenderTest, SvgIsWellFormedAndShowsEverything) {
  const std::string svg = render_svg(in);
  std::string why;
  ASSERT_TRUE(well_formed(svg, why)) << why;
  EXPECT_EQ(count(svg, "class=\"ring\""), w.rings().size());
  EXPECT_EQ(count(svg, "<g class=\"estimate"), r.estimates.size());
  EXPECT_EQ(count(svg, "class=\"estimate best\""), 1u);
  EXPECT_EQ(count(svg, "<g class=\"preimage\""), in.preimages.size());
  EXPECT_EQ(count(svg, "class=\"truth\""), 1u);
  EXPECT_EQ(count(svg, "class=\"scale\""), 1u);
  EXPECT_EQ(count(svg, "class=\"legend\""), 1u);
  // What a reader looks for: every reading's ray from the best estimate, the preimages apart in
  // their inset, the truth ringed.
  EXPECT_EQ(count(svg, "<g class=\"ray\""), in.readings.size());
  EXPECT_EQ(count(svg, "<g class=\"inset\""), 1u);
  EXPECT_LT(svg.find("<g class=\"cloud\""), svg.find("<g class=\"inset\""));
  EXPECT_GT(svg.find("<g class=\"preimage\""), svg.find("<g class=\"inset\""));
  EXPECT_EQ(count(svg, "class=\"truth-ring\""), 1u);
}

// A ray ends where the reading says, from the sensor of the best estimate: its end is the
// estimate's sensor position plus d along its heading (in the picture's pixels).
TEST_F(RenderTest, RaysStartAtTheBestEstimateAndHaveTheReadingsLength) {
  const std::string svg = render_svg(in);
  const std::regex line("<g class=\"ray\"[^>]*><line x1=\"([-0-9.]+)\" y1=\"([-0-9.]+)\" x2=\"([-0-9.]+)\" y2=\"([-0-9.]+)\"");
  std::vector<double> lengths;
  double x0 = 0, y0 = 0;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), line); it != std::sregex_iterator(); ++it) {
    x0 = std::stod((*it)[1]);
    y0 = std::stod((*it)[2]);
    lengths.push_back(std::hypot(std::stod((*it)[3]) - x0, std::stod((*it)[4]) - y0));
  }
  ASSERT_EQ(lengths.size(), in.readings.size());
  // Pixels per metre from the scale bar: its line and its label in metres.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(svg, m, std::regex("<g class=\"scale\"><line x1=\"([0-9.]+)\" y1=\"[0-9.]+\" x2=\"([0-9.]+)\"[^>]*/><text[^>]*>([0-9.]+) m")));
  const double scale = (std::stod(m[2]) - std::stod(m[1])) / std::stod(m[3]);
  for (std::size_t i = 0; i < lengths.size(); ++i) EXPECT_NEAR(lengths[i] / scale, in.readings[i].distance, 0.02) << i;
}

TEST_F(RenderTest, ProjectedCloudCoversTheTruth) {
  const std::string svg = render_svg(in);
  const std::size_t t = svg.find("<g class=\"truth\"");
  ASSERT_NE(t, std::string::npos);
  std::smatch m;
  const std::string tail = svg.substr(t);
  ASSERT_TRUE(std::regex_search(tail, m, std::regex("cx=\"([0-9.]+)\" cy=\"([0-9.]+)\"")));
  const double cx = std::stod(m[1]), cy = std::stod(m[2]);
  const std::size_t c0 = svg.find("<g class=\"cloud\""), c1 = svg.find("</g>", c0);
  const std::string cloud = svg.substr(c0, c1 - c0);
  const std::regex rect("<rect x=\"([0-9.]+)\" y=\"([0-9.]+)\" width=\"([0-9.]+)\" height=\"([0-9.]+)\"/>");
  bool covered = false;
  for (auto it = std::sregex_iterator(cloud.begin(), cloud.end(), rect); it != std::sregex_iterator(); ++it) {
    const double x = std::stod((*it)[1]), y = std::stod((*it)[2]), wd = std::stod((*it)[3]), ht = std::stod((*it)[4]);
    covered = covered || (x - 0.01 <= cx && cx <= x + wd + 0.01 && y - 0.01 <= cy && cy <= y + ht + 0.01);
  }
  EXPECT_TRUE(covered) << "the truth's pixel is not under the projected cloud";
}

TEST_F(RenderTest, MeshCountsMatchTheClouds) {
  std::size_t voxels = in.cloud.size();
  for (const VoxelCloud& c : in.preimages) voxels += c.size();
  ASSERT_GT(voxels, 0u);
  const std::string ply = render_ply(in);
  EXPECT_EQ(ply.rfind("ply\nformat ascii 1.0\n", 0), 0u);
  EXPECT_NE(ply.find("element vertex " + std::to_string(8 * voxels) + "\n"), std::string::npos);
  EXPECT_NE(ply.find("element face " + std::to_string(6 * voxels) + "\n"), std::string::npos);
  const std::string body = ply.substr(ply.find("end_header\n") + 11);
  EXPECT_EQ(static_cast<std::size_t>(std::count(body.begin(), body.end(), '\n')), 14 * voxels);
  const std::string obj = render_obj(in);
  EXPECT_EQ(count(obj, "\nv "), 8 * voxels);
  EXPECT_EQ(count(obj, "\nf "), 6 * voxels);
}

}  // namespace
}  // namespace fdml

namespace fdml {
namespace {

// The PNG is made without a shell: a file name with a quote and a space reaches rsvg-convert as it
// is, and a conversion that fails is an error, not a silent success.
TEST(SvgToPng, QuotesInNamesAndFailuresAreHandled) {
  const std::string dir = ::testing::TempDir() + "/fdml_svg_to_png";
  std::filesystem::create_directories(dir);
  const std::string svg = dir + "/it's a map.svg", png = dir + "/it's a map.png";
  std::ofstream(svg) << R"(<svg xmlns="http://www.w3.org/2000/svg" width="8" height="8"><rect width="8" height="8"/></svg>)";
  std::filesystem::remove(png);
  if (!svg_to_png(svg, png)) GTEST_SKIP() << "rsvg-convert is not installed";
  EXPECT_TRUE(std::filesystem::exists(png));
  const std::string bad = dir + "/broken.svg";
  std::ofstream(bad) << "<svg";
  EXPECT_THROW(svg_to_png(bad, dir + "/broken.png"), IoError);
}

}  // namespace
}  // namespace fdml
