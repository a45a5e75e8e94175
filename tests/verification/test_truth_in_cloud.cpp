// Verification suite (DESIGN §3 "Completeness"): on every shipped scene and on generated scenes
// with holes, for random and adversarial poses, with and without bounded noise and with short
// translations, the true pose's voxel is in the certified cloud in every trial.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <numbers>
#include <optional>

#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

constexpr double kPi = std::numbers::pi;

struct Scene {
  Workspace w;
  RayShooter shooter;
  Localizer localizer;
  std::vector<Point2> reflex;
  explicit Scene(Workspace ws) : w(ws), shooter(w), localizer(w), reflex(test::reflex_vertices(w)) {}
};

struct Stats {
  long trials = 0, adversarial = 0;
  // Runs with sub-voxels, polish or slabs against the plain cloud (none of them).
  long voxels = 0, plain_voxels = 0, outside_plain = 0, components = 0, plain_components = 0;
  std::map<int, std::vector<double>> fraction;  // per k: cloud voxels / n³
  std::map<int, std::vector<int>> components_by_k;
};

int resolution_for(int k) { return k == 1 ? test::resolution(40, 16) : k == 2 ? test::resolution(64, 24) : test::resolution(128, 40); }

// A pose whose first beam grazes a reflex vertex (to the doubles' precision: its exact reading, by
// the exact shooter, is the vertex's or the wall's behind it; the exactly grazing case is
// test_hypotheses' AReadingThatGrazesAReflexVertexKeepsTheTruth).
bool grazing_pose(const Scene& s, Rng& rng, Pose<double>& q) {
  if (s.reflex.empty()) return false;
  for (int tries = 0; tries < 50; ++tries) {
    const Point2 v = s.reflex[rng.next() % s.reflex.size()];
    const Point2 p = test::random_point_in(s.w, rng);
    const double dist = std::hypot(v.x - p.x, v.y - p.y);
    if (dist < 1e-3) continue;
    const RayHit hit = s.shooter.shoot(p, Point2{v.x - p.x, v.y - p.y});
    if (!hit.hit || std::abs(hit.distance - dist) > 1e-9 * (1 + dist)) continue;  // v not visible
    q = {p.x, p.y, std::atan2(v.y - p.y, v.x - p.x)};
    return true;
  }
  return false;
}

// The (subdivision, polish, slabs) of a run that is compared with the plain cloud (none of them).
struct AgainstPlain {
  int subdivision = 1, polish = 1;
  bool slabs = true;
};

// With the default options, or with `against` and then also with neither.
void run_trial(const Scene& s, Rng& rng, int k, bool noise, bool translate, bool adversarial, Stats& st,
               std::optional<AgainstPlain> against = std::nullopt) {
  Pose<double> q;
  if (adversarial) {
    if (!grazing_pose(s, rng, q)) return;
  } else {
    const Point2 p = test::random_point_in(s.w, rng);
    q = {p.x, p.y, rng.uniform(-kPi, kPi)};
  }
  const double sigma = noise ? std::array{0.002, 0.01, 0.03}[rng.next() % 3] : 0.0;
  std::vector<Measurement> ms;
  for (int i = 0; i < k; ++i) {
    Measurement m;
    m.motion = {0, 0, wrap_angle(i * kPi / 4)};
    if (translate && i > 0) {
      m.motion.dx = rng.uniform(-0.15, 0.15);
      m.motion.dy = rng.uniform(-0.15, 0.15);
    }
    const Pose<double> sp = compose(q, m.motion);
    if (s.w.locate({sp.x, sp.y}) != Location::Inside) {
      m.motion.dx = m.motion.dy = 0;  // keep the sensor inside W
    }
    const Pose<double> sp2 = compose(q, m.motion);
    m.distance = s.shooter.h(sp2.x, sp2.y, sp2.theta);
    m.distance += sigma > 0 ? rng.uniform(-sigma, sigma) : 0.0;
    if (m.distance <= 1e-6) return;
    ms.push_back(m);
  }
  LocalizeOptions o;
  o.resolution = resolution_for(k);
  // Theorem C asks for ε > 0 (proofs/04): noise-free readings are taken with a tolerance of 1e-9.
  o.tolerance = sigma > 0 ? sigma : 1e-9;
  if (against) {
    o.subdivision = against->subdivision;
    o.polish = against->polish;
    o.slabs = against->slabs;
  }
  const Result r = s.localizer.localize(ms, o);
  ASSERT_NE(r.status, Status::BudgetExceeded);
  const Grid g(s.w.bbox(), o.resolution);
  const int i = g.cell_x(q.x), j = g.cell_y(q.y), kk = g.cell_theta(q.theta);
  ASSERT_TRUE(r.cloud.contains(i, j, kk)) << s.w.name() << " pose " << q.x << " " << q.y << " " << q.theta << " k=" << k
                                          << " noise " << sigma << " translate " << translate << " adversarial "
                                          << adversarial << " subdivision " << o.subdivision << " polish " << o.polish
                                          << " slabs " << o.slabs;
  if (against) {
    o.subdivision = 1;
    o.polish = 1;
    o.slabs = false;
    const Result plain_result = s.localizer.localize(ms, o);
    const VoxelCloud& plain = plain_result.cloud;
    st.voxels += static_cast<long>(r.cloud.size());
    st.plain_voxels += static_cast<long>(plain.size());
    st.components += r.components;
    st.plain_components += plain_result.components;
    for (const std::uint64_t key : r.cloud.keys()) {
      const VoxelIndex v = VoxelCloud::index_of(key);
      st.outside_plain += !plain.contains(v.i, v.j, v.k);
    }
  }
  ++st.trials;
  st.adversarial += adversarial;
  const double n3 = std::pow(static_cast<double>(o.resolution), 3);
  st.fraction[k].push_back(r.cloud.size() / n3);
  st.components_by_k[k].push_back(r.components);
}

TEST(Verification, TruthIsAlwaysInTheCertifiedCloud) {
  std::vector<Workspace> ws;
  for (const std::string& f : test::shipped_maps()) ws.push_back(read_poly(test::map_path(f)));
  ws.push_back(generate_scene(70));  // the paper's random scene
  for (std::uint64_t seed : {1, 2, 3}) {
    SceneOptions o;
    o.vertices = 40;
    o.holes = 2 + static_cast<int>(seed);
    ws.push_back(generate_scene(100 + seed, o));
  }
  Stats st;
  Rng rng(2024);
  long case_no = 0;
  for (const Workspace& w : ws) {
    const Scene s(w);
    for (int k : {1, 2, 3, 6})
      for (int variant = 0; variant < 8; ++variant) {
        const bool noise = variant & 1, translate = variant & 2, adversarial = variant & 4;
        for (int rep = 0; rep < (k == 1 ? 4 : 9); ++rep) {
          if (!test::sampled(case_no++)) continue;
          run_trial(s, rng, k, noise, translate, adversarial, st);
          if (HasFatalFailure()) return;
        }
      }
  }
  EXPECT_GE(st.trials, test::scaled(2000));
  EXPECT_GE(st.adversarial, test::scaled(500));
  for (auto& [k, f] : st.fraction) {
    std::sort(f.begin(), f.end());
    auto& c = st.components_by_k[k];
    std::sort(c.begin(), c.end());
    std::printf("k=%d: %zu trials, cloud fraction of n^3 median %.2e max %.2e, components median %d max %d\n", k,
                f.size(), f[f.size() / 2], f.back(), c[c.size() / 2], c.back());
  }
  std::printf("%ld trials (%ld adversarial), truth in the cloud in all of them\n", st.trials, st.adversarial);
  // Not trivially large: with six readings the cloud is a few voxels around each solution, under
  // 210 (a fraction 1e-4 of n³ at n = 128) for most poses and under 10,486 (5e-3) for all.
  const auto& f6 = st.fraction[6];
  const double n3 = std::pow(resolution_for(6), 3.0);
  EXPECT_LT(f6[f6.size() / 2] * n3, 1e-4 * std::pow(128, 3));
  EXPECT_LT(f6.back() * n3, 5e-3 * std::pow(128, 3));
}

// Trials on the shipped maps and a generated 40-gon with 3 holes, each compared with the plain
// cloud; `options(rep)` gives the (subdivision, polish, slabs) of repetition `rep`.
template <class Options>
Stats against_plain(std::uint64_t scene_seed, std::uint64_t rng_seed, std::initializer_list<int> ks, Options options) {
  std::vector<Workspace> ws;
  for (const std::string& f : test::shipped_maps()) ws.push_back(read_poly(test::map_path(f)));
  SceneOptions so;
  so.vertices = 40;
  so.holes = 3;
  ws.push_back(generate_scene(scene_seed, so));
  Stats st;
  Rng rng(rng_seed);
  long case_no = 0;
  for (const Workspace& w : ws) {
    const Scene s(w);
    for (int k : ks)
      for (int variant = 0; variant < 8; ++variant)
        for (int rep = 0; rep < 3; ++rep) {
          if (!test::sampled(case_no++)) continue;
          run_trial(s, rng, k, variant & 1, variant & 2, variant & 4, st, options(rep));
          if (::testing::Test::HasFatalFailure()) return st;
        }
  }
  return st;
}

// Sub-voxels check the readings jointly inside a voxel: still complete, and a tighter cloud.
TEST(Verification, SubdividedCloudHoldsTheTruthAndIsTighter) {
  const Stats st = against_plain(205, 77, {2, 3, 6}, [](int rep) { return AgainstPlain{2 + rep % 2, 1}; });
  if (HasFatalFailure()) return;
  std::printf("%ld trials: %ld voxels subdivided, %ld plain, %ld outside the plain cloud\n", st.trials, st.voxels,
              st.plain_voxels, st.outside_plain);
  EXPECT_GE(st.trials, test::scaled(150));
  EXPECT_LT(static_cast<double>(st.voxels), 0.9 * static_cast<double>(st.plain_voxels));
  // Both clouds are certified; the sub-voxels see the same walls through tighter fans.
  EXPECT_LE(st.outside_plain, st.voxels / 1000);
}

// Polish tests the voxels of small components again on sub-voxels: it only removes voxels,
// never the truth's, and most of the small components that the readings met in different
// corners of a voxel go.
TEST(Verification, PolishedCloudHoldsTheTruthAndHasFewerComponents) {
  const Stats st = against_plain(206, 78, {2, 3, 4, 6}, [](int rep) { return AgainstPlain{1, rep % 2 ? 4 : 8}; });
  if (HasFatalFailure()) return;
  std::printf("%ld trials: %ld voxels in %ld components polished, %ld voxels in %ld components plain\n", st.trials,
              st.voxels, st.components, st.plain_voxels, st.plain_components);
  EXPECT_GE(st.trials, test::scaled(200));
  EXPECT_EQ(st.outside_plain, 0);  // polish removes voxels and adds none
  EXPECT_LT(static_cast<double>(st.components), 0.8 * static_cast<double>(st.plain_components));
}

// Slabs (proofs/03 E12) ask the readings to fit one position of a box: they only remove voxels,
// never the truth's, and with several readings the cloud is tighter.
TEST(Verification, SlabsDropVoxelsWhereTheReadingsFitNoCommonPosition) {
  const Stats st = against_plain(207, 79, {2, 3, 6}, [](int) { return AgainstPlain{1, 1, true}; });
  if (HasFatalFailure()) return;
  std::printf("%ld trials: %ld voxels with slabs, %ld without\n", st.trials, st.voxels, st.plain_voxels);
  EXPECT_GE(st.trials, test::scaled(150));
  EXPECT_EQ(st.outside_plain, 0);
  EXPECT_LT(static_cast<double>(st.voxels), 0.95 * static_cast<double>(st.plain_voxels));
}

}  // namespace
}  // namespace fdml
