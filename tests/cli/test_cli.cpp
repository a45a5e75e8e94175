// The command-line contract of DESIGN §8, exercised through the real executable.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "fdml/version.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace {

struct CliRun {
  int code;
  std::string out, err;
};

CliRun run_cli(const std::string& args) {
  // ctest runs test cases in parallel processes: keep their files apart.
  const std::string dir = ::testing::TempDir() + "/fdml_" + ::testing::UnitTest::GetInstance()->current_test_info()->name();
  std::filesystem::create_directories(dir);
  const std::string out = dir + "/out.txt", err = dir + "/err.txt";
  const std::string cmd = std::string(FDML_CLI) + " " + args + " >" + out + " 2>" + err + " </dev/null";
  const int status = std::system(cmd.c_str());
  auto slurp = [](const std::string& p) {
    std::ifstream f(p);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  };
  return {WEXITSTATUS(status), slurp(out), slurp(err)};
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string dir = ::testing::TempDir() + "/fdml_" + ::testing::UnitTest::GetInstance()->current_test_info()->name();
  std::filesystem::create_directories(dir);
  const std::string p = dir + "/" + name;
  std::ofstream(p) << text;
  return p;
}

// A cloud file (DESIGN §7): its header, how many voxels, and whether one holds the pose.
struct CloudFile {
  bool header = false, holds = false;
  std::size_t voxels = 0;
};

CloudFile read_cloud(const std::string& path, double x, double y, double theta) {
  CloudFile c;
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line)) {
    if (line[0] == '#') {
      c.header = true;
      continue;
    }
    std::istringstream ls(line);
    std::array<double, 6> b;
    for (double& v : b) {
      ls >> v;
      EXPECT_TRUE(ls) << line;
    }
    ++c.voxels;
    c.holds = c.holds || (b[0] <= x && x <= b[1] && b[2] <= y && y <= b[3] && b[4] <= theta && theta <= b[5]);
  }
  return c;
}

void expect_one_line_error(const CliRun& r, const std::string& fragment) {
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find(fragment), std::string::npos) << "'" << fragment << "' not in: " << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(Cli, SimulateThenLocalizeFollowsTheContract) {
  const CliRun sim = run_cli("simulate --map lab_lidar --seed 5 --noise 0.01");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const auto m = nlohmann::json::parse(sim.out);
  ASSERT_EQ(m["measurements"].size(), 6u);
  EXPECT_EQ(m["tolerance"], 0.01);
  ASSERT_TRUE(m.contains("truth"));
  const std::string mf = write_temp("m.json", sim.out), cf = ::testing::TempDir() + "/cloud.txt";
  const CliRun loc = run_cli("localize --map lab_lidar --measurements " + mf + " --resolution 120 --json --cloud " + cf);
  ASSERT_EQ(loc.code, 0) << loc.err;
  const auto j = nlohmann::json::parse(loc.out);
  for (const char* key : {"status", "mode", "resolution", "cloud_voxels", "components", "estimates", "timing_ms"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["mode"], "certified");
  EXPECT_EQ(j["resolution"], 120);
  ASSERT_GE(j["estimates"].size(), 1u);
  for (const char* key : {"x", "y", "theta", "loss", "voxels"}) EXPECT_TRUE(j["estimates"][0].contains(key)) << key;
  // The cloud file holds the truth and has the documented format.
  const CloudFile c = read_cloud(cf, m["truth"][0], m["truth"][1], m["truth"][2]);
  EXPECT_TRUE(c.header);
  EXPECT_EQ(c.voxels, j["cloud_voxels"].get<std::size_t>());
  EXPECT_TRUE(c.holds) << "the truth is not in the exported cloud";
}

TEST(Cli, SubdivideKeepsTheTruthWithFewerVoxels) {
  const CliRun sim = run_cli("simulate --map checkpoint --seed 3 --k 3");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const std::string mf = write_temp("sub.json", sim.out);
  const auto truth = nlohmann::json::parse(sim.out)["truth"];
  std::size_t plain = 0;
  for (const int s : {1, 2}) {
    const std::string cf = ::testing::TempDir() + "/sub" + std::to_string(s) + ".txt";
    const CliRun loc = run_cli("localize --map checkpoint --measurements " + mf + " --resolution 64 --json --subdivide " +
                               std::to_string(s) + " --cloud " + cf);
    ASSERT_EQ(loc.code, 0) << loc.err;
    const auto j = nlohmann::json::parse(loc.out);
    EXPECT_EQ(j["resolution"], 64);
    const std::size_t voxels = j["cloud_voxels"];
    if (s == 1) plain = voxels;
    else EXPECT_LT(voxels, plain);
    EXPECT_TRUE(read_cloud(cf, truth[0], truth[1], truth[2]).holds) << "subdivision " << s;
  }
  expect_one_line_error(run_cli("localize --map checkpoint --measurements " + mf + " --subdivide 9"), "subdivision");
}

TEST(Cli, PolishKeepsTheTruthAndDropsSmallComponents) {
  for (const int seed : {1, 5}) {
    const CliRun sim = run_cli("simulate --map checkpoint --seed " + std::to_string(seed) + " --k 4");
    ASSERT_EQ(sim.code, 0) << sim.err;
    const std::string mf = write_temp("polish.json", sim.out);
    const auto truth = nlohmann::json::parse(sim.out)["truth"];
    int plain_components = 0;
    std::size_t plain_voxels = 0;
    for (const std::string polish : {"1", "8"}) {
      const std::string cf = ::testing::TempDir() + "/polish" + polish + ".txt";
      const CliRun loc = run_cli("localize --map checkpoint --measurements " + mf +
                                 " --resolution 64 --json --polish " + polish + " --cloud " + cf);
      ASSERT_EQ(loc.code, 0) << loc.err;
      const auto j = nlohmann::json::parse(loc.out);
      EXPECT_TRUE(j["timing_ms"].contains("polish"));
      EXPECT_TRUE(read_cloud(cf, truth[0], truth[1], truth[2]).holds) << "seed " << seed << " polish " << polish;
      if (polish == "1") {
        plain_components = j["components"];
        plain_voxels = j["cloud_voxels"];
        EXPECT_GT(plain_components, 1) << seed;
      } else {
        EXPECT_LT(j["components"].get<int>(), plain_components) << seed;
        EXPECT_LT(j["cloud_voxels"].get<std::size_t>(), plain_voxels) << seed;
      }
    }
    for (const char* bad : {"0", "65"})
      expect_one_line_error(run_cli("localize --map checkpoint --measurements " + mf + " --polish " + bad), "polish");
  }
}

TEST(Cli, SimulateFromAPose) {
  const CliRun sim = run_cli("simulate --map square-room --pose 0.5,1,0 --k 2 --step 3.141592653589793");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const auto m = nlohmann::json::parse(sim.out);
  EXPECT_NEAR(m["measurements"][0]["distance"].get<double>(), 1.5, 1e-12);
  EXPECT_NEAR(m["measurements"][1]["distance"].get<double>(), 0.5, 1e-12);
}

TEST(Cli, BadInputGetsOneLineNamingTheFileAndProblem) {
  const std::string good = write_temp("good.json", R"({"measurements": [{"motion": [0,0,0], "distance": 1}]})");
  expect_one_line_error(run_cli("localize --map nowhere.poly --measurements " + good), "nowhere.poly");
  const std::string self = write_temp("bowtie.poly", "0 0\n2 2\n2 0\n0 2\n");
  expect_one_line_error(run_cli("localize --map " + self + " --measurements " + good), "self-intersecting");
  const std::string empty = write_temp("empty.poly", "");
  expect_one_line_error(run_cli("localize --map " + empty + " --measurements " + good), "empty.poly");
  expect_one_line_error(run_cli("localize --map " + ::testing::TempDir() + " --measurements " + good),
                        "unsupported map format");
  const std::string bad = write_temp("bad.json", R"({"measurements": [{"motion": [0,0,0], "distance": -2}]})");
  expect_one_line_error(run_cli("localize --map lab --measurements " + bad), "bad.json: measurements[0].distance");
  const std::string broken = write_temp("broken.json", "{\"measurements\": [");
  expect_one_line_error(run_cli("localize --map lab --measurements " + broken), "broken.json:1: malformed JSON");
  expect_one_line_error(run_cli("localize --map lab --measurements " + good + " --resolution 2"), "resolution");
  expect_one_line_error(run_cli("localize --map lab --measurements " + good + " --resolution 100000"), "memory budget");
  expect_one_line_error(run_cli("localize --map lab --measurements " + good + " --mode fancy"), "unknown mode 'fancy'");
  expect_one_line_error(run_cli("simulate --map lab --pose 100,100,0"), "not inside the workspace");
  expect_one_line_error(run_cli("simulate --map lab --pose 1,x,0"), "--pose");
  // Usage errors too: one line, not CLI11's two.
  expect_one_line_error(run_cli("simulate --map lab --pose 1,1,0 --seed 3"), "--pose excludes --seed");
  expect_one_line_error(run_cli("localize --map lab"), "--measurements or --bag is required");
  // A bag that is not there is named, whether or not this build reads bags (ROS 1 found or not).
  expect_one_line_error(run_cli("localize --map lab --bag /nonexistent/robot.bag"), "/nonexistent/robot.bag");
  EXPECT_EQ(run_cli("localize --map lab").code, 106);
  expect_one_line_error(run_cli("localize --map lab --measurements " + good + " --frobnicate"), "--frobnicate");
  expect_one_line_error(run_cli("bench --frobnicate"), "--frobnicate");
  EXPECT_EQ(run_cli("localize --help").code, 0);
  // Every subcommand's help lists its own options (bench parses its own).
  const CliRun bench_help = run_cli("bench --help");
  EXPECT_EQ(bench_help.code, 0);
  EXPECT_NE(bench_help.out.find("--resolutions"), std::string::npos) << bench_help.out;
  EXPECT_NE(bench_help.out.find("--active"), std::string::npos) << bench_help.out;
}

// --motions takes any motions, e.g. a suggestion, in suggest's syntax; a move that would carry the
// sensor through a wall is refused.
TEST(Cli, SimulateAfterMotions) {
  // square-room is [0, 2] x [0, 2]: from (0.5, 1) facing +x.
  const CliRun sim = run_cli("simulate --map square-room --pose 0.5,1,0 --motions '0,0,0;0.25,0,0;0,0.5,1.5707963267948966;-0.25,0,3.141592653589793'");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const auto m = nlohmann::json::parse(sim.out);
  ASSERT_EQ(m["measurements"].size(), 4u);
  const double expected[] = {1.5, 1.25, 0.5, 0.25};  // the last: back to x = 0.25, then facing -x
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(m["measurements"][i]["distance"].get<double>(), expected[i], 1e-12) << i;
  EXPECT_EQ(m["measurements"][1]["motion"][0].get<double>(), 0.25);
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --motions '0,0,0;-0.6,0,0'"),
                        "motions[1]: the move of 0.600000 m meets a wall after 0.500000 m");
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --motions '0,0'"), "--motions");
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --motions ''"), "at least one motion");
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --tolerance nan"), "--tolerance");
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --tolerance -0.1"), "--tolerance");
  expect_one_line_error(run_cli("--threads -1 simulate --map square-room --pose 0.5,1,0"), "--threads");
  expect_one_line_error(run_cli("generate-scene --seed 1 --holes 1000"), "holes must be in [0, 100]");
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --motions '0,0,0' --k 3"), "excludes");
  std::string many;
  for (int i = 0; i < 33; ++i) many += "0,0," + std::to_string(0.1 * i) + ";";
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --motions '" + many + "'"), "1 to 32 readings, found 33");
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --k 33"), "k: must be in [1, 32]");
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --step nan"), "step: must be finite");
  expect_one_line_error(run_cli("simulate --map square-room --pose 0.5,1,0 --step inf"), "step: must be finite");
}

TEST(Cli, Demo) {
  const CliRun r = run_cli("demo");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("status: unique"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("truth's voxel in the certified cloud: yes"), std::string::npos) << r.out;
}

std::string slurp_file(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(Cli, SameInputsGiveIdenticalBytesAcrossRunsAndThreadCounts) {
  // Noisy readings (several components, refined estimates), on an exact and an interval map.
  const CliRun sim = run_cli("simulate --map lab_lidar --seed 11 --k 4 --noise 0.01");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const std::string mf = write_temp("m.json", sim.out);
  for (const std::string map : {"lab_lidar", "lab_lidar --map-tolerance 0.02"}) {
    std::string first_json, first_cloud;
    for (const int threads : {1, 2, 8, 8, 1}) {
      const std::string cf = write_temp("cloud.txt", "");
      const CliRun r = run_cli("--threads " + std::to_string(threads) + " localize --map " + map + " --measurements " + mf +
                               " --resolution 96 --json --no-timings --cloud " + cf);
      ASSERT_EQ(r.code, 0) << r.err;
      EXPECT_NE(r.out.find("\"timing_ms\":{}"), std::string::npos) << r.out;
      const std::string cloud = slurp_file(cf);
      EXPECT_GT(cloud.size(), 100u);
      if (first_json.empty()) {
        first_json = r.out;
        first_cloud = cloud;
        EXPECT_GT(nlohmann::json::parse(r.out)["components"].get<int>(), 1) << map;
      } else {
        EXPECT_EQ(r.out, first_json) << map << ", " << threads << " threads";
        EXPECT_EQ(cloud, first_cloud) << map << ", " << threads << " threads";
      }
    }
  }
}

TEST(Cli, OccupancyGridMapLocalizesAndConverts) {
  // Readings from the exact lab polygon, which lies inside the shipped grid's unknown band.
  const CliRun sim = run_cli("simulate --map lab_lidar --seed 4");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const std::string mf = write_temp("m.json", sim.out);
  const std::string yaml = std::string(FDML_DATA_DIR) + "/maps/lab_occupancy.yaml";
  const CliRun loc = run_cli("localize --map " + yaml + " --measurements " + mf + " --resolution 128 --json");
  ASSERT_EQ(loc.code, 0) << loc.err;
  const auto j = nlohmann::json::parse(loc.out);
  EXPECT_EQ(j["truth_in_component_box"], true) << loc.out;
  // With the map's index of edge lists, the truth too, from fewer edge bounds.
  const CliRun indexed = run_cli("localize --map " + yaml + " --measurements " + mf + " --resolution 128 --json --map-index");
  ASSERT_EQ(indexed.code, 0) << indexed.err;
  const auto ji = nlohmann::json::parse(indexed.out);
  EXPECT_EQ(ji["truth_in_component_box"], true) << indexed.out;
  EXPECT_LT(ji["edge_bounds"].get<double>(), j["edge_bounds"].get<double>());
  // With a cache file: built and saved the first time, read the second (the same answer), and
  // a cache of another map is rebuilt with a note on stderr.
  const std::string cache = ::testing::TempDir() + "/fdml_lab_grid.index";
  std::filesystem::remove(cache);
  const std::string cached = "localize --map " + yaml + " --measurements " + mf + " --resolution 128 --json --no-timings --map-index-cache " + cache;
  const CliRun c1 = run_cli(cached), c2 = run_cli(cached);
  ASSERT_EQ(c1.code, 0) << c1.err;
  ASSERT_EQ(c2.code, 0) << c2.err;
  EXPECT_NE(c1.err.find("no cache yet; built the index and saved it there"), std::string::npos) << c1.err;
  EXPECT_EQ(c2.err.find("map index"), std::string::npos) << c2.err;
  EXPECT_EQ(c1.out, c2.out);
  EXPECT_EQ(nlohmann::json::parse(c2.out)["edge_bounds"], ji["edge_bounds"]);
  const CliRun foreign = run_cli("localize --map lab_lidar --measurements " + mf + " --resolution 64 --json --map-index-cache " + cache);
  ASSERT_EQ(foreign.code, 0) << foreign.err;
  EXPECT_NE(foreign.err.find("the index of another map"), std::string::npos) << foreign.err;

  const std::string out = ::testing::TempDir() + "/fdml_lab_grid.poly";
  const CliRun conv = run_cli("convert " + yaml + " --out " + out);
  ASSERT_EQ(conv.code, 0) << conv.err;
  const std::string inner = ::testing::TempDir() + "/fdml_lab_grid.inner.poly";
  const std::string outer = ::testing::TempDir() + "/fdml_lab_grid.outer.poly";
  EXPECT_NE(conv.out.find("fdml_lab_grid.inner.poly"), std::string::npos) << conv.out;
  // Both rings of the interval read back as valid maps.
  for (const std::string& f : {inner, outer}) {
    const CliRun r = run_cli("localize --map " + f + " --measurements " + mf + " --resolution 64 --json");
    EXPECT_EQ(r.code, 0) << f << ": " << r.err;
  }
  // An exact map converts to one file, and WKT round-trips to the same answer.
  const std::string wkt = ::testing::TempDir() + "/fdml_lab.wkt";
  ASSERT_EQ(run_cli("convert lab_lidar --out " + wkt).code, 0);
  const CliRun a = run_cli("localize --map lab_lidar --measurements " + mf + " --resolution 64 --json --no-timings");
  const CliRun b = run_cli("localize --map " + wkt + " --measurements " + mf + " --resolution 64 --json --no-timings");
  EXPECT_EQ(a.out, b.out);
  // --map, as every other subcommand takes it, names the same input.
  const std::string wkt2 = ::testing::TempDir() + "/fdml_lab_named.wkt";
  ASSERT_EQ(run_cli("convert --map lab_lidar --out " + wkt2).code, 0);
  EXPECT_EQ(run_cli("localize --map " + wkt2 + " --measurements " + mf + " --resolution 64 --json --no-timings").out, a.out);
  expect_one_line_error(run_cli("convert lab_lidar --out x.svg"), "unknown map format '.svg'");
  expect_one_line_error(run_cli("localize --map lab --measurements " + mf + " --map-tolerance -1"), "map tolerance");
  expect_one_line_error(run_cli("localize --map lab --measurements " + mf + " --map-seed 1,2"), "seed");
  expect_one_line_error(run_cli("localize --map lab --measurements " + mf + " --unknown obstacle"), "occupancy grids");
  expect_one_line_error(run_cli("localize --map " + yaml + " --measurements " + mf + " --unknown free"),
                        "expected may-be-free or obstacle");
  // Unknown pixels read as obstacles: the result says which meaning it assumed.
  const CliRun may = run_cli("localize --map " + yaml + " --measurements " + mf + " --resolution 64 --json");
  const CliRun obst = run_cli("localize --map " + yaml + " --measurements " + mf + " --resolution 64 --json --unknown obstacle");
  ASSERT_EQ(may.code, 0) << may.err;
  ASSERT_EQ(obst.code, 0) << obst.err;
  EXPECT_NE(obst.out.find("read as obstacles"), std::string::npos);
  EXPECT_EQ(may.out.find("read as obstacles"), std::string::npos);
  // Thin walls read as solid: said in the result too; only for grids, and only the two meanings.
  const CliRun solid = run_cli("localize --map " + yaml + " --measurements " + mf + " --resolution 64 --json --thin-walls solid");
  ASSERT_EQ(solid.code, 0) << solid.err;
  EXPECT_NE(solid.out.find("read as solid walls"), std::string::npos);
  EXPECT_EQ(may.out.find("read as solid walls"), std::string::npos);
  expect_one_line_error(run_cli("localize --map lab --measurements " + mf + " --thin-walls solid"), "occupancy grids");
  expect_one_line_error(run_cli("localize --map " + yaml + " --measurements " + mf + " --thin-walls thick"),
                        "expected may-have-gaps or solid");
  // A clearance: said in the result, exit 4 when it is no distance, and only for grids.
  const CliRun clear = run_cli("localize --map " + yaml + " --measurements " + mf + " --resolution 64 --json --clearance 0.1");
  ASSERT_EQ(clear.code, 0) << clear.err;
  EXPECT_NE(clear.out.find("at least 0.1 m from every obstacle"), std::string::npos);
  EXPECT_EQ(may.out.find("from every obstacle"), std::string::npos);
  const CliRun negative = run_cli("localize --map " + yaml + " --measurements " + mf + " --clearance -0.1");
  EXPECT_EQ(negative.code, 4);
  expect_one_line_error(negative, "--clearance");
  expect_one_line_error(run_cli("localize --map lab --measurements " + mf + " --clearance 0.1"), "occupancy grids");
  expect_one_line_error(run_cli("localize --map " + yaml + " --measurements " + mf + " --clearance 1000"),
                        "no position of the map has that clearance");
  const std::string bad_yaml = write_temp("bad.yaml", "image: none.pgm\n");
  expect_one_line_error(run_cli("localize --map " + bad_yaml + " --measurements " + mf), "missing key 'resolution'");
}

TEST(Cli, SuggestRanksMotionsAsJson) {
  const CliRun sim = run_cli("simulate --map lab_lidar --seed 8 --k 2");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const std::string mf = write_temp("m.json", sim.out);
  const CliRun r = run_cli("suggest --map lab_lidar --measurements " + mf + " --resolution 96 --top 5");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "ambiguous");
  ASSERT_EQ(j["suggestions"].size(), 5u);
  double last = 0;
  for (const auto& s : j["suggestions"]) {
    ASSERT_EQ(s["motion"].size(), 3u);
    EXPECT_GE(s["expected_components"].get<double>(), last - 0.01);
    last = s["expected_components"];
    EXPECT_EQ(s["predicted"].size(), j["considered"].size());
  }
  expect_one_line_error(run_cli("suggest --map lab_lidar --measurements " + mf + " --top 0"), "--top");
  EXPECT_TRUE(j["separable"].get<bool>());
  const CliRun two = run_cli("suggest --map lab_lidar --measurements " + mf + " --candidates '0,0,0.5;0.1,0,1.0'");
  ASSERT_EQ(two.code, 0) << two.err;
  EXPECT_LE(nlohmann::json::parse(two.out)["suggestions"].size(), 2u);
  expect_one_line_error(run_cli("suggest --map lab_lidar --measurements " + mf + " --candidates '0,0'"), "expected x,y,theta");
  // Given but empty is not "the default candidates".
  expect_one_line_error(run_cli("suggest --map lab_lidar --measurements " + mf + " --candidates ''"), "at least one motion");
  expect_one_line_error(run_cli("suggest --map lab_lidar --measurements " + mf + " --max-hypotheses 0"), "max_hypotheses");
  const CliRun few = run_cli("suggest --map lab_lidar --measurements " + mf + " --resolution 96 --max-hypotheses 20");
  ASSERT_EQ(few.code, 0) << few.err;
  EXPECT_FALSE(nlohmann::json::parse(few.out)["suggestions"].empty());
  // The first reading's own motion is the only candidate: nothing new to suggest, and no claim
  // that the components are twins.
  const CliRun none = run_cli("suggest --map lab_lidar --measurements " + mf + " --candidates '0,0,0'");
  ASSERT_EQ(none.code, 0) << none.err;
  const auto jn = nlohmann::json::parse(none.out);
  EXPECT_TRUE(jn["suggestions"].empty());
  EXPECT_TRUE(jn["inseparable"].empty());
  EXPECT_FALSE(jn["separable"].get<bool>());
  EXPECT_NE(jn.value("message", "").find("no candidate"), std::string::npos);
}

// --active and --speed choose their own counts only when none is given: an explicit --trials or
// --poses is taken as it is, also when it equals the Table I default of 100.
TEST(Cli, BenchTakesItsCountsAndResolutionsAsGiven) {
  auto header = [](const std::string& args) {
    const CliRun r = run_cli("bench " + args);
    EXPECT_EQ(r.code, 0) << r.err;
    return r.out.substr(0, r.out.find('\n'));
  };
  const std::string active = "--active --scenes square-room --resolutions 16 --max-readings 2";
  EXPECT_NE(header(active + " --trials 100").find(" 100 trials per scene"), std::string::npos);
  EXPECT_NE(header(active).find(" 30 trials per scene"), std::string::npos);
  EXPECT_NE(header(active + " --trials 7").find(" 7 trials per scene"), std::string::npos);
  const std::string speed = "--speed --map square-room --resolutions 16";
  EXPECT_NE(header(speed + " --poses 100").find(" 100 poses"), std::string::npos);
  EXPECT_NE(header(speed + " --trials 100").find(" 100 poses"), std::string::npos);
  EXPECT_NE(header(speed).find(" 20 poses"), std::string::npos);
  // --threads after "bench", as after every other subcommand.
  EXPECT_NE(header(speed + " --poses 2 --threads 1").find(", 1 thread(s)"), std::string::npos);
  EXPECT_NE(run_cli("--threads 1 bench " + speed + " --poses 2").out.find(", 1 thread(s)"), std::string::npos);
  expect_one_line_error(run_cli("bench --active --trials 0"), "--trials");
  expect_one_line_error(run_cli("bench --speed --poses -3"), "--poses");
  // Lists of n are read whole, before anything runs; --active takes one n.
  const CliRun bad_n = run_cli("bench --speed --map square-room --resolutions 16,abc");
  expect_one_line_error(bad_n, "bench --resolutions: expected a number, found 'abc'");
  EXPECT_EQ(bad_n.out, "");
  expect_one_line_error(run_cli("bench --resolutions 50,1e2 --scenes square-room"), "found '1e2'");
  expect_one_line_error(run_cli("bench --active --resolutions 64,128"), "one n, found '64,128'");
  expect_one_line_error(run_cli("bench --active --max-readings 1"), "--max-readings");
  expect_one_line_error(run_cli("bench --resolutions ,"), "no value");
  const std::string csv = write_temp("bad_points.csv", "header\nsquare-room,certified,50,3,x,1,1,1,1,0,1,1,1,1\n");
  expect_one_line_error(run_cli("bench --replot " + csv + " --plots " + csv + ".d"), csv + ":2: expected a number, found 'x'");
}

// Splits one CSV line (RFC 4180: a quoted field may hold commas and doubled quotes).
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> v(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted && c == '"' && i + 1 < line.size() && line[i + 1] == '"') v.back() += '"', ++i;
    else if (c == '"') quoted = !quoted;
    else if (c == ',' && !quoted) v.emplace_back();
    else v.back() += c;
  }
  return v;
}

// `fdml bench --real-maps` on a small grid: every row of its CSV has one field per column, the
// variants whose names hold commas among them, and the truth is in every certified cloud.
TEST(Cli, BenchRealMapsCsvHasOneFieldPerColumn) {
  const std::string csv = write_temp("real_maps.csv", "");
  const CliRun r = run_cli("bench --real-maps --maps " + std::string(FDML_DATA_DIR) +
                           "/maps/lab_occupancy.yaml --poses 2 --modes certified --resolutions 64 --csv " + csv);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream f(csv);
  std::string line;
  std::getline(f, line);
  const std::vector<std::string> header = csv_fields(line);
  ASSERT_EQ(header[0], "map");
  const auto truth = std::find(header.begin(), header.end(), "truth_rate") - header.begin();
  ASSERT_LT(truth, static_cast<long>(header.size()));
  int rows = 0, with_comma = 0;
  while (std::getline(f, line)) {
    const std::vector<std::string> v = csv_fields(line);
    ASSERT_EQ(v.size(), header.size()) << line;
    ++rows;
    with_comma += v[0].find(',') != std::string::npos;
    EXPECT_EQ(std::stod(v[static_cast<std::size_t>(truth)]), 1.0) << line;
  }
  EXPECT_GE(rows, 6);  // the lab, the grid's four variants and its world
  EXPECT_GE(with_comma, 3);
}

// The closed loop of `fdml bench --active`: every policy keeps the truth at every step, and the
// oracle's bound holds: no policy ends `unique` with 3 readings in more runs than the bound line
// says some candidate could (all policies share the first two readings).
TEST(Cli, BenchActiveKeepsTheTruthAndItsBoundHolds) {
  const std::string csv = write_temp("active.csv", "");
  const CliRun r = run_cli("bench --active --scenes lab --trials 3 --oracle --max-readings 4 --resolutions 64 --csv " + csv);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream f(csv);
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line, "scene,policy,trial,readings,unique,twins,truth_always,mean_suggest_ms");
  std::map<std::string, int> rows, unique_at_three;
  while (std::getline(f, line)) {
    std::vector<std::string> v;
    std::stringstream ls(line);
    for (std::string x; std::getline(ls, x, ',');) v.push_back(x);
    ASSERT_EQ(v.size(), 8u) << line;
    EXPECT_EQ(v[0], "lab");
    ++rows[v[1]];
    const int readings = std::stoi(v[3]);
    EXPECT_GE(readings, 2) << line;
    EXPECT_LE(readings, 4) << line;
    EXPECT_EQ(v[6], "1") << "truth lost: " << line;
    unique_at_three[v[1]] += readings == 3 && v[4] == "1";
  }
  EXPECT_EQ(rows, (std::map<std::string, int>{{"active", 3}, {"fixed", 3}, {"oracle", 3}}));
  const auto at = r.out.find("some candidate leaves 1 component in ");
  ASSERT_NE(at, std::string::npos) << r.out;
  int bound = -1, runs = -1;
  ASSERT_EQ(std::sscanf(r.out.c_str() + at, "some candidate leaves 1 component in %d of %d runs", &bound, &runs), 2);
  EXPECT_LE(runs, 3);
  for (const auto& [policy, n] : unique_at_three) EXPECT_LE(n, bound) << policy;
  EXPECT_EQ(unique_at_three["oracle"], bound);  // the oracle takes such a candidate when there is one
  expect_one_line_error(run_cli("bench --active --candidates narrow"), "--candidates");
}

}  // namespace

namespace {

TEST(Cli, VersionAndProgramOptionsAfterTheSubcommand) {
  const CliRun v = run_cli("--version");
  EXPECT_EQ(v.code, 0) << v.err;
  // The version, and where the bundled maps are found: the build tree mirrors an install prefix.
  EXPECT_EQ(v.out.substr(0, v.out.find('\n') + 1), std::string("fdml ") + fdml::version_string + "\n");
  const std::string maps = std::filesystem::path(FDML_CLI).parent_path().parent_path().string() + "/share/fdml/maps";
  EXPECT_NE(v.out.find("bundled maps: " + maps + "\n"), std::string::npos) << v.out;
  const CliRun sim = run_cli("simulate --map lab --seed 2");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const std::string mf = write_temp("m.json", sim.out);
  const CliRun before = run_cli("--threads 1 localize --map lab --measurements " + mf + " --resolution 64 --json --no-timings");
  const CliRun after = run_cli("localize --map lab --measurements " + mf + " --resolution 64 --json --no-timings --threads 1");
  ASSERT_EQ(before.code, 0) << before.err;
  EXPECT_EQ(after.code, 0) << after.err;
  EXPECT_EQ(after.out, before.out);
  expect_one_line_error(run_cli("localize --map lab --measurements " + mf + " --threads -1"), "--threads");
  // A mistyped scene lists the bundled ones (exit 2); --help shows each option's default.
  const CliRun typo = run_cli("localize --map labb --measurements " + mf);
  EXPECT_EQ(typo.code, 2);
  expect_one_line_error(typo, "labb: no such map file, and no bundled scene of that name (bundled: lab, ");
  EXPECT_NE(run_cli("localize --help").out.find("--resolution INT=200"), std::string::npos);
}

// A cloud cut short by its budget says so in its header (soundness review finding 7).
TEST(Cli, ACloudCutShortByItsBudgetSaysItIsPartial) {
  const CliRun sim = run_cli("simulate --map floor-plan --seed 3 --k 2");
  ASSERT_EQ(sim.code, 0) << sim.err;
  const std::string mf = write_temp("m.json", sim.out), cloud = write_temp("cloud.txt", "");
  auto header = [&] {
    std::ifstream f(cloud);
    std::string text, line;
    while (std::getline(f, line) && line[0] == '#') text += line + "\n";
    return text;
  };
  const CliRun cut = run_cli("localize --map floor-plan --measurements " + mf +
                             " --resolution 512 --time-budget-ms 1 --json --cloud " + cloud);
  ASSERT_EQ(cut.code, 0) << cut.err;
  ASSERT_EQ(nlohmann::json::parse(cut.out)["status"], "budget_exceeded") << cut.out;
  EXPECT_NE(header().find("# status budget_exceeded\n"), std::string::npos) << header();
  EXPECT_NE(header().find("certify nothing"), std::string::npos) << header();
  const CliRun full = run_cli("localize --map floor-plan --measurements " + mf + " --resolution 64 --json --cloud " + cloud);
  ASSERT_EQ(full.code, 0) << full.err;
  EXPECT_NE(header().find("# status " + nlohmann::json::parse(full.out)["status"].get<std::string>() + "\n"),
            std::string::npos);
  EXPECT_EQ(header().find("partial"), std::string::npos) << header();
}

}  // namespace
