// Active localization: suggest_next ranks motions by how well they separate the hypotheses.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "fdml/cspace/grid.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

constexpr double kPi = std::numbers::pi;

// A 4 m × 2 m room, symmetric under the half turn about (2, 1), except (optionally) a notch of
// 0.4 m × 0.3 m in the middle of the top wall.
Workspace room(bool notch) {
  if (!notch) return Workspace::from_rings({{{0, 0}, {4, 0}, {4, 2}, {0, 2}}});
  return Workspace::from_rings({{{0, 0}, {4, 0}, {4, 2}, {2.2, 2}, {2.2, 2.3}, {1.8, 2.3}, {1.8, 2}, {0, 2}}});
}

// A result with exactly the two given hypotheses, one voxel each, as localize() reports them.
Result two_hypotheses(const Localizer& L, Pose<double> a, Pose<double> b, int n) {
  const Grid g(L.map().outer().bbox(), n);
  std::vector<std::uint64_t> keys{VoxelCloud::key_of(g.cell_x(a.x), g.cell_y(a.y), g.cell_theta(a.theta)),
                                  VoxelCloud::key_of(g.cell_x(b.x), g.cell_y(b.y), g.cell_theta(b.theta))};
  std::sort(keys.begin(), keys.end());
  Result r;
  r.status = Status::Ambiguous;
  r.resolution = n;
  r.cloud = VoxelCloud(n, keys);
  int count = 0;
  const std::vector<int> label = r.cloud.components(count);
  EXPECT_EQ(count, 2);
  r.components = 2;
  for (const Pose<double>& q : {a, b}) {
    Estimate e;
    e.pose = q;
    e.voxels = 1;
    const std::uint64_t key = VoxelCloud::key_of(g.cell_x(q.x), g.cell_y(q.y), g.cell_theta(q.theta));
    e.component = label[std::lower_bound(r.cloud.keys().begin(), r.cloud.keys().end(), key) - r.cloud.keys().begin()];
    r.estimates.push_back(e);
  }
  return r;
}

TEST(Suggest, TopMotionSeparatesHalfTurnTwinsThroughTheNotch) {
  const Localizer L(room(true));
  const Pose<double> a{1.0, 1.0, 0.0}, b{3.0, 1.0, -kPi};
  // The readings so far cannot tell them apart: heading 0 and π/2 give 3 m and 1 m for both.
  for (const double dth : {0.0, kPi / 2})
    EXPECT_NEAR(L.predicted_reading(a, {0, 0, dth}), L.predicted_reading(b, {0, 0, dth}), 1e-12);
  const SuggestResult s = L.suggest_next(two_hypotheses(L, a, b, 128), default_candidates());
  ASSERT_FALSE(s.ranked.empty());
  EXPECT_TRUE(s.separable);
  EXPECT_TRUE(s.inseparable.empty());
  const Motion<double> g = s.ranked.front().motion;
  EXPECT_GT(std::abs(L.predicted_reading(a, g) - L.predicted_reading(b, g)), 0.05)
      << "top motion " << g.dx << ", " << g.dy << ", " << g.dtheta << " does not separate the twins";
  EXPECT_DOUBLE_EQ(s.ranked.front().expected_components, 1.0);
  EXPECT_EQ(s.ranked.front().groups, 2);
  // Motions ranked after one that separates never separate better.
  for (std::size_t i = 1; i < s.ranked.size(); ++i)
    EXPECT_GE(s.ranked[i].expected_components, s.ranked[i - 1].expected_components);
}

TEST(Suggest, ExactSymmetryIsReportedNotChased) {
  const Localizer L(room(false));
  const Pose<double> a{1.0, 0.8, 0.3}, b{3.0, 1.2, 0.3 - kPi};
  const SuggestResult s = L.suggest_next(two_hypotheses(L, a, b, 128), default_candidates());
  EXPECT_FALSE(s.separable);
  ASSERT_EQ(s.inseparable.size(), 1u);
  EXPECT_EQ(s.inseparable[0].size(), 2u);
  for (const Suggestion& sg : s.ranked) EXPECT_EQ(sg.groups, 1) << sg.motion.dx << ", " << sg.motion.dtheta;
}

TEST(Suggest, MovesNeverLeaveTheMap) {
  // Hypotheses facing a wall 5 cm ahead: moving forward by 0.1 m would cross it.
  const Localizer L(room(true));
  const Pose<double> a{3.95, 1.0, 0.0}, b{1.0, 0.05, -kPi / 2};
  const SuggestResult s = L.suggest_next(two_hypotheses(L, a, b, 128), default_candidates());
  ASSERT_FALSE(s.ranked.empty());
  const RayShooter shooter(room(true));
  int moves = 0;
  for (const Suggestion& sg : s.ranked) {
    EXPECT_FALSE(sg.motion.dx > 0) << "a forward move crosses the wall ahead";
    for (const Pose<double>& q : {a, b}) {
      const Pose<double> moved = compose(q, Motion<double>{sg.motion.dx, sg.motion.dy, 0});
      EXPECT_EQ(L.workspace().locate({moved.x, moved.y}), Location::Inside);
    }
    moves += sg.motion.dx != 0;
  }
  EXPECT_GT(moves, 0);  // backing away is allowed
}

TEST(Suggest, AReadingAlongAMoveProvesItFree) {
  // One hypothesis faces a wall 5 cm ahead; the reading taken along the initial heading says 1 m.
  const Localizer L(room(true));
  const Pose<double> a{3.95, 1.0, 0.0}, b{1.0, 1.0, 0.0};
  const Result r = two_hypotheses(L, a, b, 128);
  auto forward_moves = [&](double reading) {
    SuggestOptions so;
    so.measured.push_back({});
    so.measured.back().motion = {0, 0, 0};
    so.measured.back().distance = reading;
    std::vector<double> steps;
    for (const Suggestion& sg : L.suggest_next(r, default_candidates(), so).ranked)
      if (sg.motion.dx > 0) steps.push_back(sg.motion.dx);
    return steps;
  };
  const std::vector<double> free = forward_moves(1.0);
  EXPECT_EQ(std::count(free.begin(), free.end(), 0.1), 24);
  EXPECT_EQ(std::count(free.begin(), free.end(), 0.25), 24);
  // 0.2 m free: the 0.1 m step is proven, the 0.25 m step is not (and the hypothesis blocks it).
  const std::vector<double> short_free = forward_moves(0.2);
  EXPECT_EQ(std::count(short_free.begin(), short_free.end(), 0.1), 24);
  EXPECT_EQ(std::count(short_free.begin(), short_free.end(), 0.25), 0);
}

TEST(Suggest, WithoutAUsableCandidateNothingIsClaimed) {
  // The only candidates: a motion measured already and a move far through the walls.
  const Localizer L(room(true));
  const Result r = two_hypotheses(L, {1.0, 1.0, 0.0}, {3.0, 1.0, -kPi}, 128);
  SuggestOptions so;
  so.measured.push_back({});
  so.measured.back().motion = {0, 0, kPi / 2};
  so.measured.back().distance = 1.0;
  const SuggestResult s = L.suggest_next(r, {{0, 0, kPi / 2}, {10, 0, 0}}, so);
  EXPECT_TRUE(s.ranked.empty());
  EXPECT_TRUE(s.inseparable.empty()) << "no candidate was tried, so no symmetry is known";
  EXPECT_FALSE(s.separable);
  EXPECT_NE(s.message.find("no candidate"), std::string::npos);
  // One usable candidate that cannot tell them apart (the half turn maps it onto itself) makes
  // them inseparable, in ascending order.
  const SuggestResult t = L.suggest_next(r, {{0, 0, kPi / 2}, {0, 0, -kPi / 2}}, so);
  ASSERT_EQ(t.ranked.size(), 1u);
  ASSERT_EQ(t.inseparable.size(), 1u);
  EXPECT_EQ(t.inseparable[0], (std::vector<int>{0, 1}));
  EXPECT_TRUE(t.message.empty());
}

TEST(Suggest, ClosedLoopReachesUniqueWithTheTruthInTheCloud) {
  const Localizer L(room(true));
  const Pose<double> truth{1.0, 1.0, 0.0};
  std::vector<Measurement> rs;
  for (const double dth : {0.0, kPi / 2}) {
    Measurement m;
    m.motion = {0, 0, dth};
    m.distance = L.predicted_reading(truth, m.motion);
    rs.push_back(m);
  }
  LocalizeOptions o;
  o.resolution = 96;
  Result r = L.localize(rs, o);
  const Grid g(L.map().outer().bbox(), o.resolution);
  for (int step = 0; step < 6 && r.status == Status::Ambiguous; ++step) {
    const SuggestResult s = L.suggest_next(r, default_candidates());
    if (!s.separable) break;
    Measurement m;
    m.motion = s.ranked.front().motion;
    m.distance = L.predicted_reading(truth, m.motion);
    rs.push_back(m);
    r = L.localize(rs, o);
    EXPECT_TRUE(r.cloud.contains(g.cell_x(truth.x), g.cell_y(truth.y), g.cell_theta(truth.theta))) << "step " << step;
  }
  EXPECT_EQ(r.status, Status::Unique) << rs.size() << " readings";
  EXPECT_LE(rs.size(), 6u);
}

// The predicted range of a component holds the acceptance sets of its sampled voxels, which
// include the voxel nearest its estimate: every pose of the estimate's voxel, when that voxel is
// one of the component's, reads inside it, for every candidate kept.
TEST(Suggest, PredictedRangesHoldEveryReadingOfTheEstimatesVoxel) {
  Rng rng(7);
  const int n = 48;
  int checked = 0;
  for (const Workspace& w : test::test_scenes()) {
    const Localizer L(w);
    const RayShooter shooter(w);
    const Grid g(L.map().outer().bbox(), n);
    for (int trial = 0; trial < test::scaled(4, 1); ++trial) {
      const Point2 p = test::random_point_in(w, rng);
      const Pose<double> truth{p.x, p.y, rng.uniform(-kPi, kPi)};
      LocalizeOptions o;
      o.resolution = n;
      const Result r = L.localize(test::readings(shooter, truth, test::rotations(2)), o);
      if (r.status != Status::Ambiguous) continue;
      SuggestOptions so;
      so.max_components = 12;
      so.tolerance = trial % 2 ? 0.0 : 0.1;
      const SuggestResult s = L.suggest_next(r, default_candidates(), so);
      for (const Suggestion& sg : s.ranked)
        for (std::size_t c = 0; c < s.components.size(); ++c) {
          ASSERT_GE(sg.predicted[c][1], 0.0);  // widened by 2ε, but no reading is negative
          const Pose<double>& e = r.estimates[s.components[c]].pose;
          const int i = g.cell_x(e.x), j = g.cell_y(e.y), k = g.cell_theta(e.theta);
          const auto at = std::lower_bound(r.cloud.keys().begin(), r.cloud.keys().end(), VoxelCloud::key_of(i, j, k));
          if (at == r.cloud.keys().end() || *at != VoxelCloud::key_of(i, j, k) ||
              r.labels[at - r.cloud.keys().begin()] != r.estimates[s.components[c]].component)
            continue;
          for (int t = 0; t < 8; ++t) {
            const Pose<double> q{g.x_at(i + rng.uniform(0, 1)), g.y_at(j + rng.uniform(0, 1)), g.theta_at(k + rng.uniform(0, 1))};
            if (w.locate({q.x, q.y}) != Location::Inside) continue;
            const double h = L.predicted_reading(q, sg.motion);
            if (!std::isfinite(h)) continue;
            ASSERT_GE(h, sg.predicted[c][1]) << w.name() << " motion " << sg.motion.dx << ", " << sg.motion.dtheta;
            ASSERT_LE(h, sg.predicted[c][2]) << w.name() << " motion " << sg.motion.dx << ", " << sg.motion.dtheta;
            ++checked;
          }
        }
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(Suggest, BadInput) {
  const Localizer L(room(true));
  EXPECT_THROW(L.suggest_next(Result{}, default_candidates()), InvalidMeasurement);
  const Result r = two_hypotheses(L, {1, 1, 0}, {3, 1, -kPi}, 64);
  EXPECT_THROW(L.suggest_next(r, {}), InvalidMeasurement);
  EXPECT_THROW(L.suggest_next(r, {{0, 0, 0.5}, {NAN, 0, 0}}), InvalidMeasurement);
  EXPECT_THROW(L.suggest_next(r, {{INFINITY, 0, 0}}), InvalidMeasurement);
  Result other = r;
  other.resolution = 128;  // the cloud is of n = 64: its voxel indices mean other boxes
  EXPECT_THROW(L.suggest_next(other, default_candidates()), InvalidMeasurement);
  SuggestOptions so;
  so.clearance = NAN;
  EXPECT_THROW(L.suggest_next(r, default_candidates(), so), InvalidMeasurement);
  so = {};
  for (const int h : {0, -3, kMaxHypotheses + 1}) {
    so.max_hypotheses = h;
    EXPECT_THROW(L.suggest_next(r, default_candidates(), so), InvalidMeasurement) << h;
  }
  so.max_hypotheses = 1;
  EXPECT_FALSE(L.suggest_next(r, default_candidates(), so).ranked.empty());
}

}  // namespace
}  // namespace fdml
