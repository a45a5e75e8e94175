// map_server YAML, PGM and PNG: the pixel rule, the orientation, and one-line errors.
#include <gtest/gtest.h>
#include <png.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "fdml/error.hpp"
#include "fdml/io/map.hpp"
#include "fdml/io/measurements.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

std::string dir() {
  const std::string d = ::testing::TempDir() + "/fdml_occupancy";
  std::filesystem::create_directories(d);
  return d;
}

std::string pgm(int w, int h, const std::vector<int>& v, bool binary = true) {
  std::string s = std::string(binary ? "P5" : "P2") + "\n# made by a test\n" + std::to_string(w) + " " +
                  std::to_string(h) + "\n255\n";
  for (int x : v) s += binary ? std::string(1, static_cast<char>(x)) : std::to_string(x) + " ";
  return s;
}

void write_png(const std::string& path, int w, int h, int channels, const std::vector<std::uint8_t>& px) {
  FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_TRUE(f);
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_init_io(png, f);
  const int type = channels == 1 ? PNG_COLOR_TYPE_GRAY : channels == 2 ? PNG_COLOR_TYPE_GRAY_ALPHA
                   : channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_RGBA;
  png_set_IHDR(png, info, w, h, 8, type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int r = 0; r < h; ++r) png_write_row(png, const_cast<png_bytep>(px.data() + r * w * channels));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
}

std::string yaml(const std::string& image, const std::string& extra = "") {
  return "image: " + image + "\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n"
         "free_thresh: 0.196\n" + extra;
}

std::string write(const std::string& name, const std::string& text) {
  const std::string p = dir() + "/" + name;
  write_text_file(p, text);
  return p;
}

TEST(OccupancyYaml, PixelRuleAsMapServer) {
  // 254 free, 0 occupied, 205 (the classic unknown grey: occ = 50/255 = 0.19608 > 0.196) unknown.
  write("rule.pgm", pgm(3, 1, {254, 0, 205}));
  const OccupancyGrid g = read_occupancy_yaml(write("rule.yaml", yaml("rule.pgm")));
  ASSERT_EQ(g.width, 3);
  EXPECT_EQ(g.at(0, 0), Occupancy::Free);
  EXPECT_EQ(g.at(1, 0), Occupancy::Occupied);
  EXPECT_EQ(g.at(2, 0), Occupancy::Unknown);
  EXPECT_DOUBLE_EQ(g.resolution, 0.5);
  EXPECT_DOUBLE_EQ(g.origin_x, 1.0);
  // negate: dark is free.
  const OccupancyGrid n = read_occupancy_yaml(write("neg.yaml", yaml("rule.pgm").replace(yaml("rule.pgm").find("negate: 0"), 9, "negate: 1")));
  EXPECT_EQ(n.at(0, 0), Occupancy::Occupied);
  EXPECT_EQ(n.at(1, 0), Occupancy::Free);
  // Text PGM reads the same.
  write("rule2.pgm", pgm(3, 1, {254, 0, 205}, false));
  const OccupancyGrid t = read_occupancy_yaml(write("rule2.yaml", yaml("rule2.pgm")));
  EXPECT_EQ(t.cells, g.cells);
}

TEST(OccupancyYaml, PngChannelsAlphaAndModes) {
  // RGB: the channel average decides. (250, 250, 255) is free; (0, 0, 255) averages 85: occupied.
  write_png(dir() + "/rgb.png", 2, 1, 3, {250, 250, 255, 0, 0, 255});
  const OccupancyGrid rgb = read_occupancy_yaml(write("rgb.yaml", yaml("rgb.png")));
  EXPECT_EQ(rgb.at(0, 0), Occupancy::Free);
  EXPECT_EQ(rgb.at(1, 0), Occupancy::Occupied);
  // Gray + alpha: trinary mode averages alpha in (map_server's quirk): (0, 255) averages 127.5,
  // occ = 0.5: unknown; scale mode ignores alpha for the average: occupied.
  write_png(dir() + "/ga.png", 1, 1, 2, {0, 255});
  EXPECT_EQ(read_occupancy_yaml(write("ga.yaml", yaml("ga.png"))).at(0, 0), Occupancy::Unknown);
  EXPECT_EQ(read_occupancy_yaml(write("gas.yaml", yaml("ga.png", "mode: scale\n"))).at(0, 0), Occupancy::Occupied);
  // raw: the value is the occupancy in percent; 255 (−1) is unknown.
  write("raw.pgm", pgm(4, 1, {0, 100, 50, 255}));
  const OccupancyGrid raw = read_occupancy_yaml(write("raw.yaml", yaml("raw.pgm", "mode: raw\n")));
  EXPECT_EQ(raw.at(0, 0), Occupancy::Free);
  EXPECT_EQ(raw.at(1, 0), Occupancy::Occupied);
  EXPECT_EQ(raw.at(2, 0), Occupancy::Unknown);
  EXPECT_EQ(raw.at(3, 0), Occupancy::Unknown);
}

TEST(OccupancyYaml, TopRowIsLargestY) {
  // 4 × 3 image: an occupied frame except a free pixel at column 1 (and 2) of the middle row.
  write("orient.pgm", pgm(4, 3, {0, 0, 0, 0, 0, 254, 254, 0, 0, 0, 0, 0}));
  const MapInterval m = load_map_interval(write("orient.yaml", yaml("orient.pgm")));
  // Middle row spans y ∈ origin_y + [1, 2]·res = [−1.5, −1.0]; columns 1..2 span x ∈ [1.5, 2.5].
  EXPECT_DOUBLE_EQ(m.inner().bbox().xmin, 1.5);
  EXPECT_DOUBLE_EQ(m.inner().bbox().xmax, 2.5);
  EXPECT_DOUBLE_EQ(m.inner().bbox().ymin, -1.5);
  EXPECT_DOUBLE_EQ(m.inner().bbox().ymax, -1.0);
  // Move the free pixels to the top row's neighbour: it must be the largest y.
  write("orient2.pgm", pgm(4, 3, {0, 254, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}));
  const MapInterval top = load_map_interval(write("orient2.yaml", yaml("orient2.pgm")));
  EXPECT_DOUBLE_EQ(top.inner().bbox().ymax, -0.5);
}

void expect_io_error(const std::string& text, const std::string& needle) {
  try {
    read_occupancy_yaml(write("bad.yaml", text));
    FAIL() << "accepted: " << text;
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
  }
}

TEST(OccupancyYaml, BadFilesGetOneLineErrors) {
  write("ok.pgm", pgm(2, 2, {254, 254, 254, 254}));
  expect_io_error("resolution: 0.05\n", "missing key 'image'");
  expect_io_error("image: ok.pgm\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
                  "missing key 'resolution'");
  expect_io_error(yaml("ok.pgm").replace(yaml("ok.pgm").find("0.5"), 3, "fast"), "key 'resolution' must be a finite number");
  expect_io_error(yaml("ok.pgm").replace(yaml("ok.pgm").find("0.5"), 3, "-1"), "'resolution' must be > 0");
  expect_io_error("image: ok.pgm\nresolution: 0.5\norigin: 3\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
                  "key 'origin' must be a list");
  expect_io_error(yaml("ok.pgm", "mode: fuzzy\n"), "key 'mode' must be trinary, scale or raw");
  expect_io_error(yaml("missing.pgm"), "image 'missing.pgm' not found");
  write("x.bmp", "BM");
  expect_io_error(yaml("x.bmp"), "unsupported image format '.bmp'");
  write("deep.pgm", "P5\n2 2\n65535\n");
  expect_io_error(yaml("deep.pgm"), "unsupported PGM maxval 65535");
  write("huge.pgm", "P5\n9000 9000\n255\n");
  expect_io_error(yaml("huge.pgm"), "too large (limit 64,000,000 pixels)");
  write("short.pgm", "P5\n4 4\n255\nab");
  expect_io_error(yaml("short.pgm"), "truncated");
  write("fake.png", "\x89PNG\r\n\x1a\n garbage");
  expect_io_error(yaml("fake.png"), "fake.png: PNG");
  expect_io_error("image: [unclosed\n", "bad.yaml:");
  expect_io_error("- a\n- b\n", "expected a YAML mapping");
  expect_io_error(yaml("ok.pgm").replace(yaml("ok.pgm").find("free_thresh: 0.196"), 18, "free_thresh: 0.9"),
                  "'free_thresh' must not exceed 'occupied_thresh'");
  // Empty free space is a workspace error naming the map.
  write("black.pgm", pgm(2, 2, {0, 0, 0, 0}));
  try {
    load_map_interval(write("black.yaml", yaml("black.pgm")));
    FAIL();
  } catch (const InvalidWorkspace& e) {
    EXPECT_NE(std::string(e.what()).find("black.yaml: the occupancy grid has no free pixel"), std::string::npos) << e.what();
  }
}

TEST(OccupancyYaml, ShippedLabMapIsAnInterval) {
  const MapInterval m = load_map_interval(test::map_path("lab_occupancy.yaml"));
  ASSERT_FALSE(m.exact());
  const Workspace lab = read_poly(test::map_path("lab_lidar.poly"));
  EXPECT_LT(m.inner().area(), lab.area());
  EXPECT_GT(m.outer().area(), lab.area());
  // Every lab vertex lies in the band between the two (the band is drawn around the walls).
  for (const Point2& p : lab.rings().front()) {
    EXPECT_NE(m.outer().locate(p), Location::Outside);
    EXPECT_NE(m.inner().locate(p), Location::Inside);
  }
}

}  // namespace
}  // namespace fdml
