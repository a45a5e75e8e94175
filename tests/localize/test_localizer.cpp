// The localizer's result and the sensor model of DESIGN §6: each option stays certified (the
// truth's voxel is in the cloud) and has the effect it should.
#include <gtest/gtest.h>

#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "fdml/cspace/grid.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/io/map.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

constexpr double kStep = std::numbers::pi / 4;

using test::readings;
using test::rotations;

bool truth_in(const Result& r, const Workspace& w, const Pose<double>& q) {
  const Grid g(w.bbox(), r.resolution);
  return r.cloud.contains(g.cell_x(q.x), g.cell_y(q.y), g.cell_theta(q.theta));
}

class LabTest : public ::testing::Test {
 protected:
  Workspace w = read_poly(test::map_path("lab_lidar.poly"));
  RayShooter shooter{w};
  Localizer L{w};
  Rng rng{17};
  Pose<double> random_pose() {
    const Point2 p = test::random_point_in(w, rng);
    return {p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
  }
};

TEST_F(LabTest, SixReadingsGiveRankedEstimatesAroundTheTruth) {
  int unique = 0;
  const int trials = test::scaled(20, 4);
  for (int t = 0; t < trials; ++t) {
    const Pose<double> q = random_pose();
    LocalizeOptions o;
    o.resolution = 200;
    const Result r = L.localize(readings(shooter, q, rotations(6)), o);
    ASSERT_TRUE(truth_in(r, w, q));
    ASSERT_FALSE(r.estimates.empty());
    ASSERT_EQ(r.estimates.size(), static_cast<std::size_t>(r.components));
    unique += r.status == Status::Unique;
    for (std::size_t i = 1; i < r.estimates.size(); ++i) EXPECT_LE(r.estimates[i - 1].loss, r.estimates[i].loss);
    std::size_t voxels = 0;
    bool in_some_box = false;
    for (const Estimate& e : r.estimates) {
      voxels += e.voxels;
      EXPECT_GE(e.pose.x, e.box[0]);
      EXPECT_LE(e.pose.x, e.box[1]);
      double dth = e.pose.theta - e.box[4];
      while (dth < 0) dth += 2 * std::numbers::pi;
      EXPECT_LE(dth, e.box[5] - e.box[4] + 1e-12);
      in_some_box = in_some_box || (q.x >= e.box[0] && q.x <= e.box[1] && q.y >= e.box[2] && q.y <= e.box[3]);
    }
    EXPECT_EQ(voxels, r.cloud.size());
    EXPECT_TRUE(in_some_box);
    // Exact readings: the best estimate fits them at least as well as the voxel centre it started from.
    EXPECT_LT(r.estimates[0].loss, 1e-2);
  }
  EXPECT_GE(4 * unique, 3 * trials) << "six readings in the lab should usually pin the pose down";
}

TEST_F(LabTest, StatusInconsistentForImpossibleReadings) {
  std::vector<Measurement> ms = readings(shooter, random_pose(), rotations(3));
  for (Measurement& m : ms) m.distance = 50;  // longer than any ray in a 5.7 m room
  LocalizeOptions o;
  const Result r = L.localize(ms, o);
  EXPECT_EQ(r.status, Status::Inconsistent);
  EXPECT_TRUE(r.cloud.empty());
  EXPECT_TRUE(r.estimates.empty());
}

TEST_F(LabTest, BudgetsAreReportedNotEmptyAnswers) {
  const std::vector<Measurement> ms = readings(shooter, random_pose(), rotations(1));
  LocalizeOptions o;
  o.resolution = 512;
  o.memory_budget_mib = 16;  // a 2-manifold at n = 512 needs far more
  Result r = L.localize(ms, o);
  EXPECT_EQ(r.status, Status::BudgetExceeded);
  EXPECT_FALSE(r.message.empty());
  o.memory_budget_mib = 2048;
  o.time_budget_ms = 1;
  r = L.localize(ms, o);
  EXPECT_EQ(r.status, Status::BudgetExceeded);
  EXPECT_NE(r.message.find("time"), std::string::npos);
  o.resolution = 100000;
  EXPECT_THROW(L.localize(ms, o), ResourceLimit);
}

TEST_F(LabTest, BadQueriesAreRejected) {
  LocalizeOptions o;
  EXPECT_THROW(L.localize({}, o), InvalidMeasurement);
  std::vector<Measurement> ms = readings(shooter, random_pose(), rotations(2));
  o.resolution = 3;
  EXPECT_THROW(L.localize(ms, o), InvalidMeasurement);
  o.resolution = 64;
  ms[0].distance = -1;
  EXPECT_THROW(L.localize(ms, o), InvalidMeasurement);
  ms[0].distance = 1;
  ms[1].motion.dx = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(L.localize(ms, o), InvalidMeasurement);
  ms[1].motion.dx = 0;
  ms[1].distance = std::numeric_limits<double>::quiet_NaN();  // no return without a max range
  EXPECT_THROW(L.localize(ms, o), InvalidMeasurement);
  ms[1].distance = 1;
  o.tolerance = -0.1;
  EXPECT_THROW(L.localize(ms, o), InvalidMeasurement);
  o.tolerance = 0;
  for (const int s : {0, -2, 9}) {
    o.subdivision = s;
    EXPECT_THROW(L.localize(ms, o), InvalidMeasurement) << s;
  }
  for (const int p : {0, -1, 65}) {
    o.polish = p;
    EXPECT_THROW(L.localize(ms, o), InvalidMeasurement) << p;
  }
  o.polish = LocalizeOptions{}.polish;
  o.polish_max_boxes = -1;
  EXPECT_THROW(L.localize(ms, o), InvalidMeasurement);
  o.polish_max_boxes = LocalizeOptions{}.polish_max_boxes;
  o.subdivision = 2;
  o.resolution = 1 << 21;
  EXPECT_THROW(L.localize(ms, o), InvalidMeasurement);
  o.resolution = 64;
  o.mode = Mode::Heuristic;
  EXPECT_THROW(L.localize(ms, o), InvalidMeasurement);
  o.mode = Mode::Certified;
  o.subdivision = 1;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const double t : {0.0, -5.0, nan}) {
    o.time_budget_ms = t;
    EXPECT_THROW(L.localize(ms, o), InvalidMeasurement) << t;
  }
  o.time_budget_ms = INFINITY;  // no limit, also where the clock's count would overflow
  EXPECT_NE(L.localize(ms, o).status, Status::BudgetExceeded);
  o.time_budget_ms = 1e300;
  EXPECT_NE(L.localize(ms, o).status, Status::BudgetExceeded);
  for (const double m : {0.0, -1.0, nan}) {
    o.memory_budget_mib = m;
    EXPECT_THROW(L.localize(ms, o), InvalidMeasurement) << m;
  }
}

TEST_F(LabTest, RelativeToleranceIsCertified) {
  for (int t = 0; t < test::scaled(30, 10); ++t) {
    const Pose<double> q = random_pose();
    std::vector<Measurement> ms = readings(shooter, q, rotations(4));
    for (Measurement& m : ms) m.distance *= 1 + rng.uniform(-0.02, 0.02);
    LocalizeOptions o;
    o.resolution = test::resolution(128, 48);
    o.relative_tolerance = 0.0205;  // ε = 0.0205·d ≥ 0.02·h
    ASSERT_TRUE(truth_in(L.localize(ms, o), w, q));
  }
}

// A noisy reading near a wall may come out as 0 once clamped: with a tolerance that covers the
// noise it is a valid reading (h ≤ ε), so the truth stays.
TEST_F(LabTest, ZeroReadingsWithinToleranceKeepTheTruth) {
  int zeros = 0;
  for (int t = 0; t < test::scaled(30, 10); ++t) {
    const Pose<double> q = random_pose();
    std::vector<Measurement> ms = readings(shooter, q, rotations(4));
    const double noise = 1.5 * std::min_element(ms.begin(), ms.end(), [](const Measurement& a, const Measurement& b) {
                                 return a.distance < b.distance;
                               })->distance;
    for (Measurement& m : ms) {
      m.distance = std::max(0.0, m.distance + rng.uniform(-noise, noise));
      zeros += m.distance == 0;
    }
    LocalizeOptions o;
    o.resolution = test::resolution(64, 24);
    o.tolerance = noise;
    const Result r = L.localize(ms, o);
    ASSERT_NE(r.status, Status::Inconsistent);
    ASSERT_TRUE(truth_in(r, w, q));
  }
  EXPECT_GT(zeros, 0);
}

TEST_F(LabTest, NoReturnReadingsAreCertifiedAndConstrain) {
  int constrained = 0;
  for (int t = 0; t < test::scaled(30, 10); ++t) {
    const Pose<double> q = random_pose();
    std::vector<Measurement> ms = readings(shooter, q, rotations(4));
    // The sensor's range is just below the longest reading: that one becomes "no return".
    std::size_t longest = 0;
    for (std::size_t i = 0; i < ms.size(); ++i)
      if (ms[i].distance > ms[longest].distance) longest = i;
    const double range = 0.9 * ms[longest].distance;
    for (Measurement& m : ms) m.max_range = range;
    ms[longest].distance = std::numeric_limits<double>::quiet_NaN();
    LocalizeOptions o;
    o.resolution = test::resolution(96, 32);
    const Result with = L.localize(ms, o);
    ASSERT_TRUE(truth_in(with, w, q));
    std::vector<Measurement> without;
    for (std::size_t i = 0; i < ms.size(); ++i)
      if (i != longest) without.push_back(ms[i]);
    const Result less = L.localize(without, o);
    ASSERT_TRUE(std::includes(less.cloud.keys().begin(), less.cloud.keys().end(), with.cloud.keys().begin(),
                              with.cloud.keys().end()));
    constrained += with.cloud.size() < less.cloud.size();
  }
  EXPECT_GT(3 * constrained, 2 * test::scaled(30, 10)) << "a no-return reading should usually remove poses";
}

TEST_F(LabTest, OutliersAllowedKeepTheTruth) {
  int lost_without = 0;
  for (int t = 0; t < test::scaled(30, 10); ++t) {
    const Pose<double> q = random_pose();
    std::vector<Measurement> ms = readings(shooter, q, rotations(6));
    ms[t % 6].distance += 0.7;  // e.g. a person walked through the beam
    LocalizeOptions o;
    o.resolution = test::resolution(96, 32);
    o.tolerance = 0.005;
    o.max_outliers = 1;
    ASSERT_TRUE(truth_in(L.localize(ms, o), w, q));
    o.max_outliers = 0;
    lost_without += !truth_in(L.localize(ms, o), w, q);
  }
  EXPECT_GT(3 * lost_without, 2 * test::scaled(30, 10)) << "without the outlier allowance the corrupted reading should exclude the truth";
}

TEST_F(LabTest, MotionToleranceIsCertified) {
  for (int t = 0; t < test::scaled(30, 10); ++t) {
    const Pose<double> q = random_pose();
    std::vector<Motion<double>> nominal{{0, 0, 0}, {0.15, 0, kStep}, {0.15, 0.05, 2 * kStep}, {0, -0.1, 3 * kStep}};
    std::vector<Motion<double>> actual = nominal;
    for (std::size_t i = 1; i < actual.size(); ++i) {
      actual[i].dx += rng.uniform(-0.007, 0.007);  // |error| ≤ 0.0099 < δxy
      actual[i].dy += rng.uniform(-0.007, 0.007);
      actual[i].dtheta += rng.uniform(-0.01, 0.01);
    }
    bool inside = true;
    for (const Motion<double>& g : actual) {
      const Pose<double> s = compose(q, g);
      inside = inside && w.locate({s.x, s.y}) == Location::Inside;
    }
    if (!inside) continue;
    std::vector<Measurement> ms = readings(shooter, q, actual);
    for (std::size_t i = 0; i < ms.size(); ++i) ms[i].motion = nominal[i];
    LocalizeOptions o;
    o.resolution = test::resolution(96, 32);
    o.motion_tolerance_xy = 0.01;
    o.motion_tolerance_theta = 0.01;
    ASSERT_TRUE(truth_in(L.localize(ms, o), w, q)) << t;
  }
}

// The time budget covers the estimates: past it, the components keep their centres and the result
// says so, with the cloud complete. A query of fewer than 256 boxes does not look at the clock while
// it classifies (refine.cpp), so a budget of a nanosecond runs out only after the cloud is done.
TEST_F(LabTest, EstimatesStopAtTheTimeBudgetAndSaySo) {
  const Pose<double> q = random_pose();
  const std::vector<Measurement> ms = readings(shooter, q, rotations(6));
  LocalizeOptions o;
  o.resolution = 4;
  o.tolerance = 0.01;
  o.polish = 1;  // polish past the budget keeps voxels it would have dropped: compare the plain clouds
  const Result full = L.localize(ms, o);
  ASSERT_TRUE(full.message.empty()) << full.message;
  o.time_budget_ms = 1e-6;
  const Result cut = L.localize(ms, o);
  ASSERT_NE(cut.status, Status::BudgetExceeded) << cut.message;
  EXPECT_EQ(cut.cloud.keys(), full.cloud.keys());
  EXPECT_NE(cut.message.find("exceeded while estimating"), std::string::npos) << cut.message;
  ASSERT_EQ(cut.estimates.size(), full.estimates.size());
  for (const Estimate& e : cut.estimates) {
    EXPECT_TRUE(std::isfinite(e.loss));
    // The centre: inside the component's box.
    EXPECT_GE(e.pose.x, e.box[0]);
    EXPECT_LE(e.pose.x, e.box[1]);
    EXPECT_GE(e.pose.y, e.box[2]);
    EXPECT_LE(e.pose.y, e.box[3]);
  }
}

TEST_F(LabTest, ResultsAreIdenticalAcrossThreadCounts) {
  for (int t = 0; t < 3; ++t) {
    const Pose<double> q = random_pose();
    std::vector<Measurement> ms = readings(shooter, q, rotations(t == 0 ? 2 : 6));
    for (Measurement& m : ms) m.distance += rng.uniform(-0.01, 0.01);
    LocalizeOptions o;
    o.resolution = test::resolution(128, 48);
    o.tolerance = 0.01;
    std::vector<Result> rs;
    for (int threads : {1, 2, 8}) {
      tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
      rs.push_back(L.localize(ms, o));
    }
    for (const Result& r : rs) {
      ASSERT_EQ(r.cloud.keys(), rs[0].cloud.keys());
      ASSERT_EQ(r.estimates.size(), rs[0].estimates.size());
      for (std::size_t e = 0; e < r.estimates.size(); ++e) {
        EXPECT_EQ(r.estimates[e].pose.x, rs[0].estimates[e].pose.x);
        EXPECT_EQ(r.estimates[e].pose.theta, rs[0].estimates[e].pose.theta);
        EXPECT_EQ(r.estimates[e].loss, rs[0].estimates[e].loss);
        EXPECT_EQ(r.estimates[e].box, rs[0].estimates[e].box);
      }
    }
  }
}

// Two readings leave many components, some of them slivers along walls whose voxel centres lie
// outside W. An estimate must be a pose whose position and sensor positions are in W, unless its
// component holds no such pose (the cloud is a superset: a sensor cell may meet W while the
// sensor of no pose in W does); a dense sample of the component's voxels checks that claim.
TEST(Localizer, EstimatesArePosesInTheMap) {
  Rng rng{29};
  std::size_t estimates = 0, without_feasible_pose = 0;
  for (const Workspace& w : test::test_scenes()) {
    const RayShooter s(w);
    const Localizer L(w);
    const double step = 0.02 * std::min(w.bbox().width(), w.bbox().height());
    const std::vector<Motion<double>> gs{{0, 0, 0}, {step, 0, std::numbers::pi / 3}};
    auto feasible = [&](const Pose<double>& q) {
      if (w.locate({q.x, q.y}) == Location::Outside) return false;
      for (const Motion<double>& g : gs)
        if (const Pose<double> p = compose(q, g); w.locate({p.x, p.y}) == Location::Outside) return false;
      return true;
    };
    LocalizeOptions o;
    o.resolution = 64;
    for (int t = 0; t < test::scaled(6, 2); ++t) {
      Pose<double> q;
      do {
        const Point2 p = test::random_point_in(w, rng);
        q = {p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
      } while (!feasible(q));
      const std::vector<Measurement> ms = readings(s, q, gs);
      const Result r = L.localize(ms, o);
      ASSERT_TRUE(truth_in(r, w, q));
      for (const Estimate& e : r.estimates) {
        ++estimates;
        EXPECT_NEAR(e.loss, L.loss(e.pose, ms), 1e-12 * (1 + e.loss));
        if (feasible(e.pose)) continue;
        ++without_feasible_pose;
        constexpr int kSamples = 12;
        for (std::size_t v = 0; v < r.cloud.size(); ++v) {
          if (r.labels[v] != e.component) continue;
          const VoxelIndex x = VoxelCloud::index_of(r.cloud.keys()[v]);
          const std::array<double, 6> vb = voxel_bounds(w.bbox(), r.resolution, x.i, x.j, x.k);
          for (int a = 0; a < kSamples; ++a)
            for (int b = 0; b < kSamples; ++b)
              for (int c = 0; c < kSamples; ++c) {
                auto at = [&](int lo, int i) { return vb[lo] + (i + 0.5) / kSamples * (vb[lo + 1] - vb[lo]); };
                const Pose<double> p{at(0, a), at(2, b), at(4, c)};
                ASSERT_FALSE(feasible(p)) << "the estimate (" << e.pose.x << ", " << e.pose.y << ", " << e.pose.theta
                                          << ") is outside W, yet its component holds (" << p.x << ", " << p.y
                                          << ", " << p.theta << ")";
              }
        }
      }
    }
  }
  EXPECT_GT(estimates, 100u) << "too few components to test";
  EXPECT_LT(without_feasible_pose * 20, estimates) << "most components should hold a pose in W";
}

// The loss jumps where a ray grazes an edge, so a local search from the best voxel centre alone
// can stop short of the truth. On nav2's depot, exact readings after seven uneven turns: in the
// first three cases, local least squares from each component's best voxel centre alone ended
// 2.6–10 cm off (losses 0.003–0.022; the truth's is 0), and from each component's best few it finds
// the truth; in the last two, compass steps alone ended 3.0 and 3.7 cm off (losses 0.0017 and
// 0.0071), and Levenberg–Marquardt after them reaches the truth to rounding.
TEST(Localizer, EstimatesReachTheTruthPastAGrazedEdge) {
  const MapInterval depot = occupancy_to_map(read_occupancy_yaml(test::map_path("ros/depot.yaml")));
  const Localizer L(depot);
  const RayShooter shooter(depot.nominal());
  struct Case {
    Pose<double> truth;
    std::vector<double> turns;
  };
  const std::vector<Case> cases{
      {{3.887541716065198, 3.78826843893248, -0.6851832230168795},
       {0.8322853184475779, 0.7848348780720084, 0.8069512440569598, 0.8129663945486423,
        0.8330030295864908, 0.8291567902701444, 0.8318390681819109}},
      {{27.495758410939622, 12.022464415110585, 1.5716788619378814},
       {0.80868196467564, 0.7907113031002544, 0.8273481258612165, 0.7999510319918766,
        0.8280494141338014, 0.8382994373389294, 0.8037503097041669}},
      {{4.4933804089733655, 14.130241231081278, 0.4435609979923316},
       {0.8220250467927971, 0.7853677324708085, 0.7834515907464568, 0.8212923342809129,
        0.8055190224477433, 0.7843448456833915, 0.8363009825424097}},
      {{29.62528913665061, 1.7932129851264167, -0.5144494831523851},
       {0.825428455773915, 0.7891190720796303, 0.8093377860285483, 0.7823524354228463,
        0.8200929513920637, 0.8258742519727688, 0.814381556416643}},
      {{5.925361443434346, 3.1223497944538345, 0.7795321654960023},
       {0.8340185002730468, 0.8304261316367574, 0.8087684055756923, 0.8191786825704606,
        0.8279786246909796, 0.7850867091870228, 0.8196351390122937}}};
  for (const Case& c : cases) {
    std::vector<Motion<double>> gs{{0, 0, 0}};
    double turned = 0;
    for (const double t : c.turns) gs.push_back({0, 0, turned += t});
    LocalizeOptions o;
    o.resolution = 256;
    o.tolerance = 0.02;
    const Result r = L.localize(readings(shooter, c.truth, gs), o);
    ASSERT_FALSE(r.estimates.empty());
    const Estimate& best = r.estimates[0];
    EXPECT_NEAR(best.pose.x, c.truth.x, 1e-3) << c.truth.x << " " << c.truth.y;
    EXPECT_NEAR(best.pose.y, c.truth.y, 1e-3) << c.truth.x << " " << c.truth.y;
    EXPECT_NEAR(angle_difference(best.pose.theta, c.truth.theta), 0, 1e-3) << c.truth.x << " " << c.truth.y;
    EXPECT_LT(best.loss, 1e-8) << c.truth.x << " " << c.truth.y;
  }
}

// A voxel that a grazed edge cuts may hold several minima of the loss, so the local search starts
// from each component's best few samples (estimates.cpp): with exact readings, turns and short
// moves, some estimate must reach the truth to rounding (one start per voxel failed this).
TEST(Localizer, EstimatesOnAPolygonReachTheTruthOfExactReadings) {
  for (const char* scene : {"lab_lidar.poly", "checkpoint.poly", "scene01.poly"}) {
    const Workspace w = read_poly(test::map_path(scene));
    const RayShooter shooter(w);
    const Localizer L(w);
    Rng rng(29);
    const int trials = test::scaled(40, 8);
    for (int t = 0; t < trials; ++t) {
      const Point2 p = test::random_point_in(w, rng);
      const Pose<double> truth{p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
      std::vector<Motion<double>> gs = rotations(6);
      if (t % 2) gs[3] = {rng.uniform(0, 0.3), 0, gs[3].dtheta};
      const Pose<double> moved = compose(truth, gs[3]);
      if (shooter.locate({moved.x, moved.y}) != Location::Inside) continue;  // the move left the room
      const std::vector<Measurement> ms = readings(shooter, truth, gs);
      LocalizeOptions o;
      o.resolution = 200;
      const Result r = L.localize(ms, o);
      ASSERT_FALSE(r.estimates.empty()) << scene;
      const bool reached = std::any_of(r.estimates.begin(), r.estimates.end(), [&](const Estimate& e) {
        return std::abs(e.pose.x - truth.x) < 1e-6 && std::abs(e.pose.y - truth.y) < 1e-6 &&
               std::abs(angle_difference(e.pose.theta, truth.theta)) < 1e-6 && e.loss < 1e-12;
      });
      EXPECT_TRUE(reached) << scene << " truth " << truth.x << " " << truth.y << " " << truth.theta << ", best loss "
                           << r.estimates[0].loss << " at " << r.estimates[0].pose.x << " " << r.estimates[0].pose.y;
    }
  }
}

TEST(Localizer, SquareRoomIsAmbiguous) {
  const Workspace w = read_poly(test::map_path("square_room_2m.poly"));
  const RayShooter s(w);
  const Localizer L(w);
  LocalizeOptions o;
  o.resolution = 64;
  const Pose<double> q{0.6, 0.7, 0.3};
  const Result r = L.localize(readings(s, q, rotations(6)), o);
  EXPECT_EQ(r.status, Status::Ambiguous);
  EXPECT_GE(r.components, 4) << "a square has four symmetric poses";
  EXPECT_TRUE(truth_in(r, w, q));
}

// The map index's cache file: a Localizer of the same map reads it and answers the same; one of
// another map, of other map options (walls read as solid add strips), or a damaged file is
// rebuilt with a note, and the file then holds the new index.
// prepare() builds what a first query would, at its options: answers after it are those of a
// Localizer that never prepared (several resolutions and polish factors, so that its masks and a
// query's differ in size), and it refuses what localize() refuses.
TEST(Localizer, PrepareChangesNoAnswerAndRefusesBadOptions) {
  const MapInterval m = load_map_interval(test::map_path("ros/tb3_sandbox.yaml"));
  const Localizer prepared(m);
  const RayShooter nominal(prepared.workspace());
  Rng rng(23);
  int answers = 0;
  for (const auto& [n, polish] : {std::pair{64, 8}, std::pair{96, 4}, std::pair{128, 8}}) {
    LocalizeOptions o;
    o.resolution = n;
    o.polish = polish;
    o.tolerance = 0.02;
    prepared.prepare(o);
    const Localizer fresh(m);  // polishes its first query with masks of a window, later ones with the whole map's
    for (int t = 0; t < 3; ++t) {
      const Point2 p = test::random_point_in(m.inner(), rng);
      const std::vector<Measurement> rs =
          readings(nominal, {p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)}, rotations(6));
      const Result a = prepared.localize(rs, o), b = fresh.localize(rs, o);
      ASSERT_EQ(a.cloud.keys(), b.cloud.keys()) << "n = " << n << ", polish " << polish;
      ASSERT_EQ(a.estimates.size(), b.estimates.size());
      answers += !a.cloud.empty();
    }
  }
  EXPECT_GT(answers, 6);
  LocalizeOptions bad;
  bad.resolution = 2;
  EXPECT_THROW(prepared.prepare(bad), InvalidMeasurement);
  bad.resolution = 64;
  bad.polish = 0;
  EXPECT_THROW(prepared.prepare(bad), InvalidMeasurement);
  bad.polish = 8;
  bad.memory_budget_mib = 0.01;
  EXPECT_THROW(prepared.prepare(bad), ResourceLimit);
}

TEST(Localizer, MapIndexCacheIsReadBackAndRebuiltWhenForeignOrDamaged) {
  const std::string path = (std::filesystem::temp_directory_path() / ("fdml-index-" + std::to_string(::getpid()))).string();
  std::filesystem::remove(path);
  const std::string sandbox = test::map_path("ros/tb3_sandbox.yaml"), depot = test::map_path("ros/depot.yaml");
  auto query = [](const Localizer& L) {
    const std::vector<Measurement> rs = readings(RayShooter(L.workspace()), {0.3, -0.6, 0.4}, rotations(6));
    LocalizeOptions o;
    o.resolution = 96;
    o.tolerance = 0.02;
    return L.localize(rs, o).cloud.keys();
  };
  const Localizer first(load_map_interval(sandbox));
  const MapIndexInfo built = first.map_index(path);
  EXPECT_FALSE(built.from_cache);
  EXPECT_NE(built.note.find("no cache yet"), std::string::npos) << built.note;
  ASSERT_TRUE(std::filesystem::exists(path));
  const Localizer second(load_map_interval(sandbox));
  const MapIndexInfo read = second.map_index(path);
  EXPECT_TRUE(read.from_cache);
  EXPECT_EQ(read.note, "");
  EXPECT_EQ(read.bytes, built.bytes);
  EXPECT_FALSE(query(first).empty());
  EXPECT_EQ(query(first), query(second));
  EXPECT_TRUE(second.map_index(path).from_cache);  // asked again: the same index, nothing written

  const Localizer other(load_map_interval(depot));
  const MapIndexInfo foreign = other.map_index(path);
  EXPECT_FALSE(foreign.from_cache);
  EXPECT_NE(foreign.note.find("another map"), std::string::npos) << foreign.note;
  EXPECT_TRUE(Localizer(load_map_interval(depot)).map_index(path).from_cache);
  MapOptions solid;
  solid.thin_walls = ThinWalls::Solid;
  const MapIndexInfo options = Localizer(load_map_interval(depot, solid)).map_index(path);
  EXPECT_FALSE(options.from_cache);
  EXPECT_NE(options.note.find("another map"), std::string::npos) << options.note;

  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(std::filesystem::file_size(path) / 2));
    f.put('\x5a');
  }
  const Localizer damaged(load_map_interval(depot, solid));
  const MapIndexInfo rebuilt = damaged.map_index(path);
  EXPECT_FALSE(rebuilt.from_cache);
  EXPECT_NE(rebuilt.note.find("damaged"), std::string::npos) << rebuilt.note;
  EXPECT_TRUE(Localizer(load_map_interval(depot, solid)).map_index(path).from_cache);
  std::filesystem::remove(path);
}

// Beside the index's cache, each resolution's reach table: written by the query that builds it,
// read by a Localizer of the same map (the same answers, the file left as it was), rebuilt with a
// note when damaged.
TEST(Localizer, ReachTablesAreKeptBesideTheIndexCache) {
  const std::string path = (std::filesystem::temp_directory_path() / ("fdml-reach-" + std::to_string(::getpid()))).string();
  const std::string table = path + ".reach96";
  std::filesystem::remove(path);
  std::filesystem::remove(table);
  const std::string sandbox = test::map_path("ros/tb3_sandbox.yaml");
  LocalizeOptions o;
  o.resolution = 96;
  o.tolerance = 0.02;
  auto query = [&](const Localizer& L) {
    return L.localize(readings(RayShooter(L.workspace()), {0.3, -0.6, 0.4}, rotations(6)), o).cloud.keys();
  };
  const Localizer first(load_map_interval(sandbox));
  first.map_index(path);
  testing::internal::CaptureStderr();
  const std::vector<std::uint64_t> answer = query(first);
  EXPECT_NE(testing::internal::GetCapturedStderr().find("no cache yet; built the reach table for n = 96 and saved it"),
            std::string::npos);
  ASSERT_TRUE(std::filesystem::exists(table));
  EXPECT_GT(first.map_index().reach_bytes, 0u);
  const auto written = std::filesystem::last_write_time(table);
  const Localizer second(load_map_interval(sandbox));
  second.map_index(path);
  testing::internal::CaptureStderr();
  second.prepare(o);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(query(second), answer);
  EXPECT_EQ(std::filesystem::last_write_time(table), written);
  EXPECT_EQ(second.map_index().reach_bytes, first.map_index().reach_bytes);
  {
    std::fstream f(table, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(std::filesystem::file_size(table) / 2));
    f.put('\x5a');
  }
  const Localizer third(load_map_interval(sandbox));
  third.map_index(path);
  testing::internal::CaptureStderr();
  EXPECT_EQ(query(third), answer);
  EXPECT_NE(testing::internal::GetCapturedStderr().find("damaged"), std::string::npos);
  // Rewritten whole: a fourth reads it without a note.
  const Localizer fourth(load_map_interval(sandbox));
  fourth.map_index(path);
  testing::internal::CaptureStderr();
  fourth.prepare(o);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  std::filesystem::remove(path);
  std::filesystem::remove(table);
}

}  // namespace
}  // namespace fdml
